"""Reference rigs made by artists, read from a folder laid out like ``shared/data/rigged``.

A reference model ``NAME`` is three files in one folder:

``NAME.bind.obj``
    The mesh in its bind pose. Its vertex order is the order of the weight rows (load it with
    :func:`forcerig.load`, which keeps that order in ``Model.input_vertices``).
``NAME.joints.json``
    The artist's skeleton: ``names`` (j,), ``positions`` (j, 3) in the bind-pose world frame of
    the mesh, ``parents`` (j,) (index, -1 for a root) and ``deforming`` (j,) bool, True for the
    joints that carry skin weight (False for IK targets, pole targets and helper roots). Other
    keys are ignored.
``NAME.skin.npz``
    ``weights`` (n_vertices, j) in the mesh's vertex order, and ``names`` (j,) in the order of
    the joints file.

Only the deforming joints count, as in RigNet's evaluation: the skeleton returned holds those
alone, each re-linked to its nearest deforming ancestor.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError
from ..core.results import ReadOnlyArrays, Skeleton
from ..core.tree import parents_first
from .formats import check_regular, read_bytes, read_text
from .model import read_mesh

MESH_SUFFIX = ".bind.obj"
JOINTS_SUFFIX = ".joints.json"
SKIN_SUFFIX = ".skin.npz"

#: Rows whose deforming weights sum to less than this are refused: they cannot be renormalised.
MIN_ROW_WEIGHT = 1e-6


@dataclass(frozen=True, eq=False)
class Reference(ReadOnlyArrays):
    """An artist's rig of one mesh: deforming skeleton and skin weights.

    Attributes
    ----------
    name : str
        The model's name (the files' common prefix).
    model_path : str
        The bind-pose mesh, ``NAME.bind.obj``; ``forcerig.load(model_path)`` keeps its vertex
        order, which is the order of ``weights``' rows.
    skeleton : Skeleton
        The deforming joints only, in the mesh's coordinates. Joints are reordered (stably, as
        little as possible) so that parents come before children; ``parents`` link each joint to
        its nearest deforming ancestor, -1 when it has none. A rig whose deforming joints have
        several such roots (helper bones at the top of the hierarchy were dropped) keeps them all
        as roots with parent -1, so the skeleton may be a forest; ``skeleton.bones`` then has
        ``j - n_roots`` rows. ``surface_distance`` is each joint's distance to the mesh surface
        (input units, unsigned); ``force`` is NaN (there is no force field); ``edges`` are the
        bones, lower index first.
    weights : (n_vertices, j) float64
        Artist weights over the deforming joints, in ``skeleton`` order, each row renormalised
        to sum to 1.
    names : tuple of str
        Joint names, in ``skeleton`` order (same as ``skeleton.names``).
    joint_index : (j,) int64
        For each joint of ``skeleton``, its index in the files' full joint list.
    """

    name: str
    model_path: str
    skeleton: Skeleton
    weights: np.ndarray
    names: tuple
    joint_index: np.ndarray

    @property
    def n_joints(self) -> int:
        return self.skeleton.n_joints

    @property
    def n_vertices(self) -> int:
        return len(self.weights)


def list_references(directory) -> list[str]:
    """Names of the reference models in ``directory``: those with all three files.

    Parameters
    ----------
    directory : str or os.PathLike
        A folder laid out like ``shared/data/rigged``.

    Returns
    -------
    list of str
        Sorted model names ``NAME`` having ``NAME.bind.obj``, ``NAME.joints.json`` and
        ``NAME.skin.npz``.

    Raises
    ------
    InputError
        ``directory`` does not exist or is not a folder.
    """
    directory = os.fspath(directory)
    if not os.path.isdir(directory):
        raise InputError("no such folder of reference rigs", directory)
    files = set(os.listdir(directory))
    names = {f[: -len(JOINTS_SUFFIX)] for f in files if f.endswith(JOINTS_SUFFIX)}
    return sorted(
        n for n in names if n and n + MESH_SUFFIX in files and n + SKIN_SUFFIX in files
    )


def read_reference(directory, name: str, *, allow_unweighted: bool = False) -> Reference:
    """Read the artist rig ``name`` from ``directory``, keeping its deforming joints.

    Parameters
    ----------
    directory : str or os.PathLike
        A folder laid out like ``shared/data/rigged``.
    name : str
        The model's name; the files read are ``NAME.bind.obj``, ``NAME.joints.json`` and
        ``NAME.skin.npz``.
    allow_unweighted : bool
        Keep vertices with no weight on any deforming joint (their rows stay 0) instead of
        refusing the file: for measuring skeletons only (two of the shared rigs, bird and wasp,
        have one such point each).

    Returns
    -------
    Reference
        The deforming skeleton (parents re-linked to the nearest deforming ancestor, parents
        before children, possibly several roots) and the weights renormalised over it.

    Raises
    ------
    InputError
        A file is missing or unreadable, a key is missing or has the wrong shape, the parents do
        not form a forest, the joint names of the two files differ, the weight rows do not match
        the mesh's vertices, a weight is negative or not finite, no joint is deforming, or a
        vertex has no weight on any deforming joint. The message names the file.
    """
    directory = os.fspath(directory)
    paths = {s: os.path.join(directory, name + s) for s in (MESH_SUFFIX, JOINTS_SUFFIX, SKIN_SUFFIX)}
    for path in paths.values():
        check_regular(path, path, "reference file")

    names, positions, parents, deforming = _read_joints(paths[JOINTS_SUFFIX])
    weights = _read_weights(paths[SKIN_SUFFIX], names)
    vertices, faces = _read_mesh(paths[MESH_SUFFIX])
    if len(weights) != len(vertices):
        raise InputError(
            f"has {len(weights)} weight rows but {os.path.basename(paths[MESH_SUFFIX])} has "
            f"{len(vertices)} vertices",
            paths[SKIN_SUFFIX],
        )

    keep = np.flatnonzero(deforming)
    if len(keep) == 0:
        raise InputError("no joint is marked deforming", paths[JOINTS_SUFFIX])
    linked = _deforming_parents(parents, deforming)
    position = np.full(len(names), -1, dtype=np.int64)
    position[keep] = np.arange(len(keep))
    order, new_parents = parents_first(np.where(linked[keep] >= 0, position[linked[keep]], -1))
    keep = keep[order]

    w = weights[:, keep]
    total = w.sum(axis=1)
    empty = np.flatnonzero(total < MIN_ROW_WEIGHT)
    if len(empty) and not allow_unweighted:
        raise InputError(
            f"{len(empty)} of {len(w)} vertices (first: {int(empty[0])}) have no weight on any "
            "deforming joint",
            paths[SKIN_SUFFIX],
        )
    w = w / np.where(total < MIN_ROW_WEIGHT, 1.0, total)[:, None]

    joint_positions = positions[keep]
    surface = np.sqrt(_squared_distance_to_mesh(joint_positions, vertices, faces))
    child = np.flatnonzero(new_parents >= 0)
    edges = np.sort(np.stack([new_parents[child], child], axis=1), axis=1).astype(np.int64)
    edges = edges[np.lexsort((edges[:, 1], edges[:, 0]))] if len(edges) else edges.reshape(0, 2)
    kept_names = tuple(names[i] for i in keep)
    skeleton = Skeleton(
        positions=joint_positions,
        parents=new_parents.astype(np.int64),
        names=kept_names,
        surface_distance=surface,
        force=np.full(len(keep), np.nan),
        edges=edges,
    )
    return Reference(
        name=name,
        model_path=paths[MESH_SUFFIX],
        skeleton=skeleton,
        weights=w,
        names=kept_names,
        joint_index=keep.astype(np.int64),
    )


def _read_joints(path):
    text = read_text(path, path, what="joints JSON file")
    try:
        data = json.loads(text)
    except (RecursionError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read joints JSON ({type(exc).__name__}: {exc})", path) from None
    if not isinstance(data, dict):
        raise InputError(f"must hold a JSON object, got {type(data).__name__}", path)
    for key in ("names", "positions", "parents", "deforming"):
        if key not in data:
            raise InputError(f"has no {key!r} key", path)
    names = data["names"]
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names) or not names:
        raise InputError("'names' must be a non-empty list of strings", path)
    j = len(names)
    try:
        positions = np.array(data["positions"], dtype=np.float64)
        parents = np.array(data["parents"], dtype=np.int64)
        deforming = np.array(data["deforming"])
    except (TypeError, ValueError) as exc:
        raise InputError(f"malformed joint arrays ({exc})", path) from None
    if positions.shape != (j, 3):
        raise InputError(f"'positions' must have shape ({j}, 3), got {positions.shape}", path)
    if not np.isfinite(positions).all():
        raise InputError("'positions' holds NaN or infinite values", path)
    if parents.shape != (j,):
        raise InputError(f"'parents' must have shape ({j},), got {parents.shape}", path)
    if deforming.shape != (j,) or deforming.dtype != np.bool_:
        raise InputError(f"'deforming' must be {j} booleans, got {deforming.dtype} {deforming.shape}", path)
    bad = np.flatnonzero((parents < -1) | (parents >= j) | (parents == np.arange(j)))
    if len(bad):
        raise InputError(f"joint {int(bad[0])} has parent {int(parents[bad[0]])}, not in -1..{j - 1}", path)
    # Every chain of parents must reach -1: no cycles.
    depth_walk = parents.copy()
    for _ in range(j):
        depth_walk = np.where(depth_walk >= 0, parents[np.maximum(depth_walk, 0)], -1)
    if (depth_walk >= 0).any():
        raise InputError("'parents' holds a cycle", path)
    return names, positions, parents, deforming.astype(bool)


def _read_weights(path, names):
    try:
        with np.load(io.BytesIO(read_bytes(path, path, what="skin weights file")),
                     allow_pickle=False) as data:
            if "weights" not in data.files:
                raise InputError("has no 'weights' array", path)
            weights = np.array(data["weights"], dtype=np.float64)
            file_names = [str(n) for n in data["names"]] if "names" in data.files else None
    except InputError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"cannot read skin weights ({type(exc).__name__}: {exc})", path) from None
    if weights.ndim != 2 or weights.shape[1] != len(names):
        raise InputError(
            f"'weights' must have shape (n_vertices, {len(names)}), got {weights.shape}", path
        )
    if file_names is not None and file_names != list(names):
        raise InputError("joint 'names' differ from those of the joints file", path)
    if not np.isfinite(weights).all():
        raise InputError("'weights' holds NaN or infinite values", path)
    if (weights < 0).any():
        raise InputError(f"'weights' holds negative values (min {weights.min():.4g})", path)
    return weights


def _read_mesh(path):
    """The mesh's vertices and faces in the file's order, read as :func:`forcerig.load` reads
    (strictly: headers checked, text decoded explicitly), without its normalisation."""
    vertices, faces, *_ = read_mesh(path, None)
    if len(vertices) == 0 or len(faces) == 0:
        raise InputError("has no triangles", path)
    return vertices, faces


def _deforming_parents(parents: np.ndarray, deforming: np.ndarray) -> np.ndarray:
    """Each joint's nearest deforming strict ancestor, -1 when there is none."""
    out = parents.copy()
    for _ in range(len(parents)):
        climb = (out >= 0) & ~deforming[np.maximum(out, 0)]
        if not climb.any():
            break
        out[climb] = parents[out[climb]]
    return out


def _squared_distance_to_mesh(points, vertices, faces) -> np.ndarray:
    import igl  # start-up time: libigl loads only when a reference needs distances

    sq, _, _ = igl.point_mesh_squared_distance(
        np.ascontiguousarray(points, dtype=np.float64),
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int64),
    )
    return np.asarray(sq, dtype=np.float64).ravel()
