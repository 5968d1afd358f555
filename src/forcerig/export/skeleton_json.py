"""Skeleton JSON: the joints, their hierarchy and the force-field values, for other tools.

The file is one JSON object::

    {
      "format": "forcerig-skeleton", "format_version": 1, "forcerig_version": "0.1.0",
      "names": [...], "positions": [[x, y, z], ...], "parents": [-1, 0, ...],
      "bones": [[parent, child], ...], "edges": [[a, b], ...],
      "surface_distance": [...], "force": [...],
      "options": {...} or null
    }

Positions and surface distances are in the input mesh's units and frame; forces in unit-cube
units (paper §3.1). ``parents`` lists the root first (-1) and parents before children. Numbers
are written with Python's shortest round-trip form, so reading gives back the same float64
values; NaN or infinite values are written as ``null``.
"""

from __future__ import annotations

import json
import os

import numpy as np

from ..core.errors import InputError
from ..core.jsonable import finite_floats, options_to_dict
from ..io.atomic import atomic_write_text

FORMAT = "forcerig-skeleton"
FORMAT_VERSION = 1


def skeleton_dict(skeleton, options=None) -> dict:
    """The JSON object of a skeleton (see the module docstring)."""
    from .. import __version__

    positions = np.asarray(skeleton.positions, dtype=np.float64).reshape(-1, 3)
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "forcerig_version": __version__,
        "names": [str(n) for n in skeleton.names],
        "positions": [finite_floats(p) for p in positions],
        "parents": [int(p) for p in np.asarray(skeleton.parents)],
        "bones": np.asarray(skeleton.bones, dtype=np.int64).reshape(-1, 2).tolist(),
        "edges": np.asarray(skeleton.edges, dtype=np.int64).reshape(-1, 2).tolist(),
        "surface_distance": finite_floats(skeleton.surface_distance),
        "force": finite_floats(skeleton.force),
        "options": options_to_dict(options),
    }


def write_skeleton_json(skeleton, path, options=None) -> None:
    """Write a skeleton as JSON, atomically.

    Parameters
    ----------
    skeleton : Skeleton
        ``positions (j, 3)``, ``parents (j,)``, ``names``, ``surface_distance (j,)``,
        ``force (j,)``, ``edges (e, 2)``.
    path : str or os.PathLike
        Destination; written to a temporary file beside it and renamed, so an error midway
        leaves no file.
    options : dataclass or dict, optional
        The options that made the skeleton (a :class:`RigOptions`), stored with
        :func:`forcerig.core.jsonable.options_to_dict`.
    """
    text = json.dumps(skeleton_dict(skeleton, options), indent=1, allow_nan=False) + "\n"
    atomic_write_text(path, text)


def read_skeleton_json(path):
    """Read a skeleton JSON written by :func:`write_skeleton_json`.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Skeleton
        ``null`` surface distances or forces read as NaN; a file without ``edges`` gets the
        bones.

    Raises
    ------
    InputError
        The file is missing, not JSON, or not a valid skeleton (the message names the file and
        what is wrong).
    """
    from ..core.results import Skeleton

    source = os.fspath(path)
    if not os.path.exists(source):
        raise InputError("no such file", source)
    try:
        with open(source, encoding="utf-8") as handle:
            data = json.load(handle)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"not a skeleton JSON file ({type(exc).__name__}: {exc})", source) from None
    if not isinstance(data, dict):
        raise InputError("not a skeleton JSON file (the top level is not an object)", source)
    if data.get("format", FORMAT) != FORMAT:
        raise InputError(f"not a skeleton JSON file (format {data.get('format')!r})", source)
    missing = [k for k in ("names", "positions", "parents") if k not in data]
    if missing:
        raise InputError(f"skeleton JSON lacks {', '.join(repr(k) for k in missing)}", source)

    names = data["names"]
    if not isinstance(names, list) or not names or not all(isinstance(n, str) and n for n in names):
        raise InputError("'names' must be a non-empty list of non-empty strings", source)
    n = len(names)
    if len(set(names)) != n:
        duplicate = next(x for x in names if names.count(x) > 1)
        raise InputError(f"joint name {duplicate!r} appears more than once", source)
    positions = _array(data["positions"], source, "positions", np.float64, (n, 3))
    if not np.isfinite(positions).all():
        raise InputError("'positions' has null, NaN or infinite coordinates", source)
    parents = _array(data["parents"], source, "parents", np.int64, (n,))
    if parents[0] != -1:
        raise InputError(f"the first joint must be the root (parent -1), got {parents[0]}", source)
    bad = np.flatnonzero((parents[1:] < 0) | (parents[1:] >= np.arange(1, n))) + 1
    if len(bad):
        k = int(bad[0])
        raise InputError(
            f"joint {k} ({names[k]!r}) has parent {int(parents[k])}: parents must come before "
            "their children and only the first joint may be a root",
            source,
        )
    surface = _optional_floats(data.get("surface_distance"), n, source, "surface_distance")
    force = _optional_floats(data.get("force"), n, source, "force")
    bones = np.stack([parents[1:], np.arange(1, n)], axis=1).astype(np.int64)
    if data.get("edges") is None:
        edges = np.sort(bones, axis=1)
    else:
        edges = _array(data["edges"], source, "edges", np.int64, (None, 2))
        if len(edges) and (edges.min() < 0 or edges.max() >= n):
            raise InputError(f"'edges' refers to joints outside 0..{n - 1}", source)
    return Skeleton(
        positions=positions,
        parents=parents,
        names=tuple(names),
        surface_distance=surface,
        force=force,
        edges=edges.reshape(-1, 2),
    )


def _array(value, source, key, dtype, shape):
    try:
        if dtype is np.int64:
            if not _all_ints(value):
                raise ValueError("not integers")
        array = np.array(value, dtype=dtype)
    except (TypeError, ValueError):
        raise InputError(f"{key!r} must be a list of numbers of shape {_shape(shape)}", source) from None
    if shape[1:] == (2,) and array.size == 0:
        array = array.reshape(0, 2)
    if array.ndim != len(shape) or any(s is not None and a != s for a, s in zip(array.shape, shape)):
        raise InputError(
            f"{key!r} has shape {array.shape}, expected {_shape(shape)}", source
        )
    return array


def _all_ints(value) -> bool:
    if isinstance(value, list):
        return all(_all_ints(v) for v in value)
    return isinstance(value, int) and not isinstance(value, bool)


def _shape(shape) -> str:
    return "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"


def _optional_floats(value, n, source, key):
    if value is None:
        return np.full(n, np.nan)
    if not isinstance(value, list) or len(value) != n:
        raise InputError(f"{key!r} must be a list of {n} numbers", source)
    try:
        return np.array([np.nan if v is None else float(v) for v in value], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{key!r} must be a list of {n} numbers", source) from None
