"""Stage 1: load a mesh file, merge it into one model, normalise it into the unit cube.

The paper (§3, first paragraph) takes "triangulated polygonal models, which may contain single or
multiple individual parts" and scales them "so that its bounding box lies just inside an unit
cube". Everything inside forcerig runs in that unit cube; everything that leaves the library is
mapped back with :meth:`Model.to_input`.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from ..core.errors import InputError
from .compressed import compression_of, decompress_gltf
from .glb import pack_glb, parse_glb
from .objtext import PLAIN_OBJ_MAX_BYTES, obj_faces_clean, plain_obj_arrays
from ..core.results import Model
from ..geometry.topology import edge_pairs, face_parts, merge_rows, orient_outward, used_bounds
from . import formats


SUPPORTED_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def load(mesh, *, source: str | None = None) -> Model:
    """Read a mesh and normalise it into the unit cube (paper §3).

    Parameters
    ----------
    mesh : str, os.PathLike, trimesh.Trimesh, trimesh.Scene, or (vertices, faces) tuple
        A file (OBJ, PLY, STL, OFF, GLB/glTF), or a mesh already in memory. A scene of several
        meshes is merged into one model with its node transforms applied.
    source : str, optional
        Name used in messages; defaults to the file name.

    Returns
    -------
    Model
        The merged, normalised model. The input is never modified.

    Raises
    ------
    InputError
        The file is missing or unreadable; is binary where its format is text (or UTF-16);
        disagrees with its own header (counts, sizes), is truncated, or has face indices that
        point to no vertex; the mesh is empty, has no faces, has NaN or infinite coordinates or
        coordinates beyond 32-bit floats (what glTF stores), or is flat (all its faces in one
        plane, whatever its orientation). Text files are read as UTF-8 (a byte-order mark is
        dropped), else as Latin-1, so a comment in another encoding does not stop a mesh.

    References
    ----------
    .. [1] Liu, Wu, Ma, Liang, Ouhyoung. Automatic Animation Skeleton Construction Using
       Repulsive Force Field. Pacific Graphics 2003, §3.
    """
    if isinstance(mesh, Model):
        return mesh
    vertices, faces, uv, visual, source = read_mesh(mesh, source)
    return _build_model(vertices, faces, uv, visual, source)


def read_mesh(mesh, source):
    """The mesh as read, before merging and normalisation: ``(vertices, faces, uv, visual,
    source)``, from a path or an object :func:`load` takes (uv and visual None when the file
    carries none); every read problem an :class:`~forcerig.core.errors.InputError` naming
    ``source``."""
    if isinstance(mesh, (str, os.PathLike)):
        path = os.fspath(mesh)
        source = source or path
        suffix = os.path.splitext(path)[1].lower()
        formats.check_regular(path, source, "mesh file")
        if suffix not in SUPPORTED_SUFFIXES:
            raise InputError(
                f"unsupported file type {suffix!r}; use one of {', '.join(SUPPORTED_SUFFIXES)}",
                source,
            )
        data = formats.read_bytes(path, source, what="mesh file")
        if not data:
            raise InputError("the file is empty", source)
        loaded = _read_file(path, suffix, data, source)
        if isinstance(loaded, tuple):
            return loaded[0], loaded[1], None, None, source
    else:
        loaded = mesh
        source = source or f"<{type(mesh).__name__}>"
    import trimesh  # start-up time: only what the OBJ scanner does not read

    if isinstance(loaded, (tuple, list)) and len(loaded) == 2:
        try:
            vertices = np.array(loaded[0], dtype=np.float64)
            faces = np.array(loaded[1], dtype=np.int64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"cannot read (vertices, faces): {exc}", source) from None
        if faces.ndim == 2 and faces.shape[1] > 3 and len(faces):
            faces = _fan(faces)
        return vertices, faces, None, None, source
    if isinstance(loaded, trimesh.Scene):
        meshes = [g for g in _scene_meshes(loaded)]
        if not meshes:
            points = sum(len(getattr(g, "vertices", ())) for g in loaded.geometry.values())
            if points:
                raise InputError(f"has no faces ({points} vertices and no triangles): a point "
                                 "cloud or line drawing cannot be rigged", source)
            raise InputError("holds no triangle mesh (the file is empty or not a mesh)",
                             source)
        loaded = meshes[0] if len(meshes) == 1 else _concatenate(meshes)
    if isinstance(loaded, trimesh.PointCloud) or (
            not isinstance(loaded, trimesh.Trimesh) and hasattr(loaded, "vertices")):
        raise InputError(f"has no faces ({len(loaded.vertices)} vertices and no triangles): a "
                         "point cloud or line drawing cannot be rigged", source)
    if not isinstance(loaded, trimesh.Trimesh):
        raise InputError(f"holds no triangle mesh (read a {type(loaded).__name__})", source)
    vertices = np.array(loaded.vertices, dtype=np.float64)
    faces = np.array(loaded.faces, dtype=np.int64)
    uv = None
    visual = getattr(loaded, "visual", None)
    if visual is not None and loaded is mesh:
        # A mesh passed in memory: keep a copy, so that nothing done to the model's visual
        # (materials, textures, at export) reaches the caller's mesh.
        visual = visual.copy()
    if visual is not None and getattr(visual, "kind", None) == "texture":
        raw_uv = getattr(visual, "uv", None)
        if raw_uv is not None and len(raw_uv) == len(vertices):
            uv = np.array(raw_uv, dtype=np.float64)
    return vertices, faces, uv, visual, source


def _read_file(path: str, suffix: str, data: bytes, source: str):
    """The mesh in the bytes of ``path``: ``(vertices, faces)`` for a plain OBJ, else what
    trimesh reads, once :mod:`forcerig.io.formats` has checked the bytes against the format."""
    kwargs = {"process": False}
    if suffix == ".obj":
        data = formats.strip_bom(data)
        if len(data) <= PLAIN_OBJ_MAX_BYTES:
            plain = plain_obj_arrays(data)
            if plain is not None:
                return plain
        text = formats.decode_text(data, "OBJ", source)
        encoded = text.encode("utf-8")
        if not obj_faces_clean(np.frombuffer(encoded, dtype=np.uint8)):
            formats.check_obj(text, source)  # finds the line at fault and says what it is
        try:
            return formats.trimesh_load(encoded, "obj", path, source, maintain_order=True,
                                        **kwargs)
        except InputError:
            formats.check_obj_numbers(text, source)  # name the line, where one is to blame
            raise
    if suffix == ".off":
        text = formats.decode_text(data, "OFF", source)
        formats.check_off(text, source)
        return formats.trimesh_load(text.encode("utf-8"), "off", path, source, **kwargs)
    if suffix == ".ply":
        counts, ascii_body = formats.check_ply(data, source)
        try:
            loaded = formats.trimesh_load(data, "ply", path, source, **kwargs)
        except InputError:
            if ascii_body is not None:
                formats.check_ply_numbers(ascii_body, source)
            raise
        n_vertices = len(getattr(loaded, "vertices", ()))
        if "vertex" in counts and hasattr(loaded, "vertices") and n_vertices != counts["vertex"]:
            raise InputError(f"the header declares {counts['vertex']} vertices but the data "
                             f"holds {n_vertices}: the file disagrees with its header", source)
        return loaded
    if suffix == ".stl":
        return formats.trimesh_load(formats.check_stl(data, source), "stl", path, source,
                                    **kwargs)
    if suffix == ".gltf":
        data, file_type = formats.check_gltf(data, path, source), "gltf"
    else:
        data, file_type = formats.check_glb(data, path, source), "glb"
    data, file_type = _decompressed(data, file_type, path, source)
    return formats.trimesh_load(data, file_type, path, source, **kwargs)


def _decompressed(data: bytes, file_type: str, path: str, source: str):
    """The checked glTF ``data`` as it is, or, when its geometry is compressed (Draco,
    meshopt), a plain GLB of it (:func:`forcerig.io.compressed.decompress_gltf`)."""
    if file_type == "glb":
        document, blob = parse_glb(data, source)
    else:
        document, blob = json.loads(data), None
    if not compression_of(document):
        return data, file_type
    document, blob = decompress_gltf(document, blob, os.path.dirname(os.path.abspath(path)),
                                     source)
    return pack_glb(document, blob), "glb"


def _fan(polygons: np.ndarray) -> np.ndarray:
    """Triangulate ``(m, k)`` convex polygons into ``(m * (k - 2), 3)`` fans, in order."""
    k = polygons.shape[1]
    tris = np.stack([np.stack([polygons[:, 0], polygons[:, i], polygons[:, i + 1]], axis=1)
                     for i in range(1, k - 1)], axis=1)
    return tris.reshape(-1, 3)


def _scene_meshes(scene):
    import trimesh  # start-up time: only what the OBJ scanner does not read

    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geometry = scene.geometry[name]
        if isinstance(geometry, trimesh.Trimesh) and len(geometry.faces):
            yield geometry.copy().apply_transform(transform)


def _concatenate(meshes):
    import trimesh  # start-up time: only what the OBJ scanner does not read

    return trimesh.util.concatenate(meshes)


def _build_model(vertices, faces, uv, visual, source) -> Model:
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
        raise InputError(f"has no vertices (got an array of shape {vertices.shape})", source)
    if faces.ndim != 2 or len(faces) == 0:
        raise InputError("has no faces (a point cloud or an empty mesh cannot be rigged)", source)
    if faces.shape[1] != 3:
        raise InputError(f"faces must be triangles (got shape {faces.shape})", source)
    if faces.min() < 0:
        raise InputError(f"faces refer to a negative vertex index ({int(faces.min())})", source)
    if faces.max() >= len(vertices):
        raise InputError(
            f"faces refer to vertex {int(faces.max())} but there are {len(vertices)} vertices",
            source,
        )
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        first = int(np.argmax(bad))
        shown = ", ".join(repr(float(x)) for x in vertices[first])
        raise InputError(
            f"{int(bad.sum())} of {len(vertices)} vertices have NaN or infinite coordinates "
            f"(the first, number {first + 1} counting from 1: ({shown}))",
            source,
        )
    biggest = float(np.abs(vertices).max())
    if biggest > _FLOAT32_MAX:
        raise InputError(
            f"coordinates reach {biggest:.3g}, beyond the largest 32-bit float "
            f"({_FLOAT32_MAX:.3g}), which is what glTF stores: scale the model down "
            f"(e.g. by 1e-{int(math.floor(math.log10(biggest)))}) before rigging", source)
    lo, hi = used_bounds(np.ascontiguousarray(vertices), np.ascontiguousarray(faces))
    extent = hi - lo
    longest = float(extent.max())
    if longest <= 0 or not np.isfinite(longest):
        raise InputError("all vertices are at one point", source)
    if longest < _SMALLEST_EXTENT:
        raise InputError(
            f"the model is only {longest:.3g} across: the 32-bit floats glTF stores cannot "
            f"hold its shape below {_SMALLEST_EXTENT:g}; scale the model up (e.g. by "
            f"1e{-int(math.floor(math.log10(longest)))}) before rigging", source)
    if extent.min() <= _FLAT * longest:
        axis = "xyz"[int(np.argmin(extent))]
        raise InputError(
            f"the mesh is flat (zero thickness along {axis}): it has no interior to rig",
            source,
        )

    # Uniform scale, longest side 1, centred in the unit cube (paper §3).
    scale = 1.0 / longest
    offset = (lo + hi) / 2.0 - 0.5 / scale
    unit = (vertices - offset) * scale
    _refuse_planar(unit, faces, source)

    # Exact duplicates (seams split by UVs or normals) are one point of the surface.
    quantised = np.round(unit * 2.0**30).astype(np.int64)
    # Merged vertices are numbered by first appearance so the order follows the input.
    first, merged_index = merge_rows(quantised)
    merged_vertices = unit[first]
    merged_faces = merged_index[faces]
    _refuse_too_few_triangles(merged_faces, source)

    edges = edge_pairs(merged_faces, len(merged_vertices))
    part = face_parts(merged_faces, len(merged_vertices), edges)
    oriented = orient_outward(merged_vertices, merged_faces, part, edges)
    return Model(
        vertices=merged_vertices,
        faces=oriented,
        part=part,
        input_vertices=vertices.copy(),
        input_faces=faces.copy(),
        merged_index=merged_index.astype(np.int64),
        scale=float(scale),
        offset=offset,
        source=source,
        uv=None if uv is None else uv.copy(),
        visual=visual,
    )


#: The largest finite 32-bit float: glTF stores positions (and joints, matrices) as float32.
_FLOAT32_MAX = float(np.finfo(np.float32).max)


#: The smallest model size whose shape float32 keeps: below this, details of a thousandth of
#: the size fall under float32's smallest normal numbers (1.2e-38) and round away.
_SMALLEST_EXTENT = 1e-30


#: Thickness (as a fraction of the longest side) at or below which a mesh counts as flat.
_FLAT = 1e-9


def _refuse_planar(unit: np.ndarray, faces: np.ndarray, source: str) -> None:
    """Refuse a mesh whose used vertices all lie in one plane (or on one line), whatever its
    orientation: it encloses no volume, and its winding numbers (inflated where faces are
    repeated) would make interior voxels up out of nothing (paper §3.1 needs a solid).

    The thickness is measured along the direction of least spread of the used vertices
    (``unit`` is in the unit cube, so it is a fraction of the longest side).
    """
    used = np.zeros(len(unit), dtype=bool)
    used[faces.ravel()] = True
    points = unit[used]
    centred = points - points.mean(axis=0)
    _, axes = np.linalg.eigh(centred.T @ centred)
    thickness = float(np.ptp(centred @ axes[:, 0]))
    if thickness <= _FLAT:
        raise InputError(
            "the mesh is flat: all its faces lie in one plane, so it encloses no volume to "
            "rig (a single sheet, or one triangle repeated)", source)


def _refuse_too_few_triangles(faces: np.ndarray, source: str) -> None:
    """Refuse a mesh of fewer than 4 distinct proper triangles (after duplicate vertices are
    merged): no closed surface is smaller than a tetrahedron, and repeated copies of a few
    triangles multiply their winding numbers into interior voxels of nothing (paper §3.1
    needs a solid). The first faces settle it for any real mesh; only a mesh whose first 64
    faces hold fewer than 4 distinct triangles is counted in full."""
    def distinct(block):
        proper = block[(block[:, 0] != block[:, 1]) & (block[:, 1] != block[:, 2])
                       & (block[:, 2] != block[:, 0])]
        return len(merge_rows(np.sort(proper, axis=1))[0]) if len(proper) else 0

    if distinct(faces[:64]) >= 4 or distinct(faces) >= 4:
        return
    count = distinct(faces)
    raise InputError(
        f"has only {count} distinct triangle{'' if count == 1 else 's'} ({len(faces)} faces, "
        "the rest repeat them or have no area): it encloses no volume to rig (a closed "
        "surface needs at least 4)", source)
