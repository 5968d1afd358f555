"""Values as JSON takes them, and the pipeline's options to and from JSON objects.

The options that made a rig are written into every file that records them (the ``.glb``'s
``extras``, skeleton JSON, the evaluation report) and hashed by batch runs, all through
:func:`options_to_dict`; :func:`options_from_dict` reads them back.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["finite_floats", "json_safe", "options_from_dict", "options_to_dict"]


def json_safe(value):
    """``value`` with numpy arrays and scalars turned into lists and Python numbers, tuples
    into lists and keys into strings, so that :func:`json.dumps` takes it (NaN and infinities
    become None, which JSON can hold)."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if value is None or isinstance(value, (str, bool, int)):
        return value
    return str(value)  # paths, enums: their text


def finite_floats(values) -> list:
    """The numbers of ``values``, flattened, as Python floats, with None for NaN and infinities
    (JSON has neither)."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, float).ravel()]


def options_to_dict(options) -> dict | None:
    """The options as a JSON-ready dict: every field of a :class:`~forcerig.RigOptions`, the
    skeleton's options nested under ``skeleton``.

    Parameters
    ----------
    options : RigOptions, other dataclass instance, dict or None

    Returns
    -------
    dict or None
        None for None.

    Raises
    ------
    TypeError
        ``options`` is none of those.
    """
    if options is None:
        return None
    if dataclasses.is_dataclass(options) and not isinstance(options, type):
        return json_safe(dataclasses.asdict(options))
    if isinstance(options, dict):
        return json_safe(dict(options))
    raise TypeError(f"options must be a dataclass or a dict, got {type(options).__name__}")


def options_from_dict(data):
    """The :class:`~forcerig.RigOptions` a dict from :func:`options_to_dict` records.

    Written by another version of forcerig, a file may name options this one does not know, or
    values it no longer accepts: unknown names are left out, and skeleton options (or all the
    options) that do not validate fall back to their defaults. The defaults are those of
    anything that is not a dict.

    Parameters
    ----------
    data : dict or None

    Returns
    -------
    RigOptions
    """
    from .errors import OptionError
    from .options import RigOptions
    from ..skeleton import SkeletonOptions

    if not isinstance(data, dict):
        return RigOptions()
    known = {f.name for f in dataclasses.fields(RigOptions)}
    kwargs = {k: v for k, v in data.items() if k in known and k != "skeleton"}
    if isinstance(data.get("skeleton"), dict):
        skeleton_known = {f.name for f in dataclasses.fields(SkeletonOptions)}
        try:
            kwargs["skeleton"] = SkeletonOptions(**{
                k: (tuple(v) if isinstance(v, list) else v)
                for k, v in data["skeleton"].items() if k in skeleton_known})
        except (TypeError, ValueError, OptionError):
            pass
    try:
        return RigOptions(**kwargs)
    except (TypeError, ValueError, OptionError):
        return RigOptions()
