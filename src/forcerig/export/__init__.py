"""Writing rigs: skinned glTF binary, skeleton JSON, RigNet rig text, and posed meshes.

Every writer is atomic: the file is written to a temporary file in the same folder and renamed
into place, so an error midway leaves no partial file (and an existing file untouched).

=============  ===========  ===============================================================
format         suffix       content
=============  ===========  ===============================================================
``glb``        ``.glb``     skinned, animated glTF 2.0 binary (:mod:`.gltf`)
``json``       ``.json``    skeleton JSON: joints, hierarchy, force-field values, options
``rignet``     ``.txt``     RigNet rig text: joints, root, skin weights, hierarchy
``fbx``        ``.fbx``     binary FBX through Blender: armature, vertex groups, animation
                            (:mod:`.fbx`; needs Blender)
=============  ===========  ===============================================================
"""

from __future__ import annotations

import io
import os

import numpy as np

from ..core.defaults import FORMATS
from ..core.errors import InputError, OptionError
from ..io.atomic import atomic_write
from .gltf import read_glb, static_glb_bytes, write_glb
from .rignet import read_rignet, write_rignet
from .skeleton_json import read_skeleton_json, write_skeleton_json

__all__ = [
    "FORMATS",
    "format_for",
    "read_glb",
    "read_rignet",
    "read_skeleton",
    "read_skeleton_json",
    "write",
    "write_glb",
    "write_posed",
    "write_rignet",
    "write_skeleton_json",
]

_SUFFIXES = {suffix: name for name, suffix in FORMATS.items()}


def format_for(path, format: str | None = None) -> str:
    """The output format for ``path``: ``format`` if given, else chosen by the suffix.

    Raises
    ------
    OptionError
        Unknown format, or a suffix that names none.
    """
    if format is not None:
        key = str(format).lower()
        if key not in FORMATS:
            raise OptionError(
                f"unknown format {format!r}; use one of {', '.join(FORMATS)}"
            )
        return key
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix in _SUFFIXES:
        return _SUFFIXES[suffix]
    hint = " (write .glb: forcerig writes glTF as a binary)" if suffix == ".gltf" else ""
    raise OptionError(
        f"cannot tell the format of {os.fspath(path)!r} from its suffix {suffix or '(none)'!r}"
        f"{hint}; use .glb, .json, .txt (RigNet) or .fbx, or give the format"
    )


def write(rig, path, format: str | None = None) -> str:
    """Write a rig in the format chosen by ``format`` or the suffix of ``path``, atomically.

    Parameters
    ----------
    rig : Rig
    path : str or os.PathLike
    format : {"glb", "json", "rignet", "fbx"}, optional
        Overrides the suffix: ``.glb`` skinned glTF, ``.json`` skeleton JSON (with the options
        used), ``.txt`` RigNet rig text, ``.fbx`` FBX through Blender
        (:func:`forcerig.export.fbx.write_fbx`).

    Returns
    -------
    str
        The format written.
    """
    key = format_for(path, format)
    if key == "glb":
        write_glb(rig, path)
    elif key == "fbx":
        from .fbx import write_fbx

        write_fbx(rig, path)
    elif key == "json":
        write_skeleton_json(rig.skeleton, path, options=getattr(rig, "options", None))
    else:
        write_rignet(rig, path)
    return key


def read_skeleton(path, model=None):
    """Read a skeleton from skeleton JSON, RigNet text or one of our ``.glb`` files.

    Parameters
    ----------
    path : str or os.PathLike
    model : Model, optional
        The mesh the skeleton is meant for: its joints must lie near its bounding box (within
        the box's diagonal), which catches a skeleton from another model or in other units.

    Returns
    -------
    Skeleton

    Raises
    ------
    InputError
        Unreadable file, unknown suffix, or joints far outside the model.
    """
    source = os.fspath(path)
    suffix = os.path.splitext(source)[1].lower()
    if suffix == ".json":
        skeleton = read_skeleton_json(source)
    elif suffix == ".txt":
        skeleton, _ = read_rignet(source)
    elif suffix == ".glb":
        skeleton = read_glb(source).skeleton
    else:
        raise InputError(
            f"cannot read a skeleton from a {suffix or 'suffix-less'} file; use .json, .txt "
            "(RigNet) or .glb",
            source,
        )
    if model is not None:
        vertices = np.asarray(model.input_vertices, dtype=np.float64)
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        diagonal = float(np.linalg.norm(hi - lo))
        outside = np.linalg.norm(
            np.maximum(lo - skeleton.positions, 0) + np.maximum(skeleton.positions - hi, 0),
            axis=1,
        )
        far = np.flatnonzero(outside > diagonal)
        if len(far):
            k = int(far[0])
            raise InputError(
                f"joint {skeleton.names[k]!r} at {np.round(skeleton.positions[k], 4).tolist()} "
                f"is far outside the model {getattr(model, 'source', '')!r} (bounding box "
                f"{np.round(lo, 4).tolist()}..{np.round(hi, 4).tolist()}): a skeleton of "
                "another model, or other units?",
                source,
            )
    return skeleton


def write_posed(path, vertices, faces, *, model=None) -> str:
    """Write a posed mesh as OBJ or GLB (by suffix), atomically.

    Parameters
    ----------
    path : str or os.PathLike
        ``.obj`` or ``.glb``.
    vertices : (n, 3) array_like
        Posed vertices, e.g. from :func:`forcerig.motion.posing.pose`.
    faces : (m, 3) array_like of int
        Triangles over ``vertices`` (0-based).
    model : Model, optional
        The rig's model: in a ``.glb``, its UVs, vertex colours and material are kept.

    Returns
    -------
    str
        ``"obj"`` or ``"glb"``.

    Raises
    ------
    OptionError
        Another suffix.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"vertices must have shape (n, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must have shape (m, 3), got {faces.shape}")
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError(f"faces refer to vertex {int(faces.max())} of {len(vertices)}")
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix == ".obj":
        atomic_write(path, _obj_chunks(vertices, faces))
        return "obj"
    if suffix == ".glb":
        atomic_write(path, _lazy_glb(vertices, faces, model))
        return "glb"
    raise OptionError(
        f"cannot write a posed mesh to {os.fspath(path)!r}: use a .obj or .glb file"
    )


def _lazy_glb(vertices, faces, model):
    yield static_glb_bytes(vertices, faces, model)


def _obj_chunks(vertices, faces, block: int = 65536):
    """Wavefront OBJ text, in blocks (``v`` with 9 significant digits, 1-based ``f``)."""
    from .. import __version__

    yield f"# forcerig {__version__} posed mesh: {len(vertices)} vertices, {len(faces)} faces\n".encode()
    for start in range(0, len(vertices), block):
        buffer = io.StringIO()
        np.savetxt(buffer, vertices[start : start + block], fmt="v %.9g %.9g %.9g")
        yield buffer.getvalue().encode()
    for start in range(0, len(faces), block):
        buffer = io.StringIO()
        np.savetxt(buffer, faces[start : start + block] + 1, fmt="f %d %d %d")
        yield buffer.getvalue().encode()
