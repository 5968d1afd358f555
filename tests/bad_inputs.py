"""A corpus of bad (and awkward but good) mesh files, written by code into a folder.

Each bad case is a file a user could really hand to forcerig: one that disagrees with its own
header, is truncated, is not the format its suffix says, is binary where text is expected, has
indices that point nowhere, coordinates that no output can hold, or no volume to rig. Nothing
binary is checked in: every file is made here, deterministically.

``BAD_CASES`` maps a case name to ``(make, problem)``: ``make(folder)`` writes the file (or
folder) and returns its path; ``problem`` is a regular expression the error message must match
(case-insensitive), saying what is wrong in words. ``GOOD_CASES`` maps a name to a ``make`` of
files that must load and rig.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from forcerig.export.gltf import pack_glb

#: A unit cube: 8 corners, 12 outward triangles (1-based, for OBJ text).
CUBE_VERTICES = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                          [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=np.float64)
CUBE_FACES = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                       [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]],
                      dtype=np.int64)


def cube_obj_text(scale: float = 1.0, *, comment: str = "", newline: str = "\n",
                  normals: bool = False) -> str:
    """The cube as OBJ text, its coordinates times ``scale``; ``normals`` adds ``vn`` lines
    and ``f a//n`` corners (a file the fast plain reader leaves to the general one)."""
    lines = [f"# {comment}"] if comment else []
    lines += [f"v {float(x * scale)!r} {float(y * scale)!r} {float(z * scale)!r}"
              for x, y, z in CUBE_VERTICES]
    if normals:
        lines += ["vn 0 0 1"]
        lines += [f"f {a + 1}//1 {b + 1}//1 {c + 1}//1" for a, b, c in CUBE_FACES]
    else:
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in CUBE_FACES]
    return newline.join(lines) + newline


def _text(name: str, text: str, encoding: str = "utf-8"):
    def make(folder: Path) -> Path:
        path = Path(folder) / name
        path.write_bytes(text.encode(encoding))
        return path
    return make


def _bytes(name: str, data: bytes):
    def make(folder: Path) -> Path:
        path = Path(folder) / name
        path.write_bytes(data)
        return path
    return make


def _binary_stl(declared: int, triangles: int) -> bytes:
    """A binary STL of the cube's first ``triangles`` faces whose header says ``declared``."""
    records = b""
    for f in range(triangles):
        corners = CUBE_VERTICES[CUBE_FACES[f % 12]]
        records += struct.pack("<12fH", 0, 0, 0, *corners.ravel(), 0)
    return b"binary stl".ljust(80, b" ") + struct.pack("<I", declared) + records


def _ascii_stl() -> str:
    """The cube as ASCII STL."""
    lines = ["solid cube"]
    for face in CUBE_FACES:
        lines += ["  facet normal 0 0 0", "    outer loop"]
        lines += [f"      vertex {x:g} {y:g} {z:g}" for x, y, z in CUBE_VERTICES[face]]
        lines += ["    endloop", "  endfacet"]
    return "\n".join(lines + ["endsolid cube"]) + "\n"


def _ply_ascii(vertices_declared: int, faces_declared: int, vertices=CUBE_VERTICES,
               faces=CUBE_FACES) -> str:
    header = ["ply", "format ascii 1.0", f"element vertex {vertices_declared}",
              "property float x", "property float y", "property float z",
              f"element face {faces_declared}", "property list uchar int vertex_indices",
              "end_header"]
    body = [f"{x:g} {y:g} {z:g}" for x, y, z in vertices]
    body += [f"3 {a} {b} {c}" for a, b, c in faces]
    return "\n".join(header + body) + "\n"


def _ply_binary(vertex_count: int = 8, face_count: int = 12, cut: int = 0) -> bytes:
    header = ("ply\nformat binary_little_endian 1.0\n"
              f"element vertex {vertex_count}\nproperty float x\nproperty float y\n"
              f"property float z\nelement face {face_count}\n"
              "property list uchar int vertex_indices\nend_header\n").encode()
    body = CUBE_VERTICES.astype("<f4").tobytes()
    for a, b, c in CUBE_FACES:
        body += struct.pack("<B3i", 3, a, b, c)
    return header + (body[:-cut] if cut else body)


def _off(vertices_declared: int, faces_declared: int, vertices=CUBE_VERTICES,
         faces=CUBE_FACES) -> str:
    lines = ["OFF", f"{vertices_declared} {faces_declared} 0"]
    lines += [f"{x:g} {y:g} {z:g}" for x, y, z in vertices]
    lines += [f"3 {a} {b} {c}" for a, b, c in faces]
    return "\n".join(lines) + "\n"


def _gltf_document(buffer_uri: str | None, positions: np.ndarray, indices: np.ndarray):
    """A minimal glTF 2.0 document of one triangle mesh and its binary buffer."""
    blob = positions.astype("<f4").tobytes() + indices.astype("<u4").tobytes()
    n_bytes = positions.size * 4
    buffer = {"byteLength": len(blob)}
    if buffer_uri is not None:
        buffer["uri"] = buffer_uri
    document = {
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [buffer],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": n_bytes},
                        {"buffer": 0, "byteOffset": n_bytes, "byteLength": indices.size * 4}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(positions), "type": "VEC3",
             "min": positions.min(axis=0).tolist(), "max": positions.max(axis=0).tolist()},
            {"bufferView": 1, "componentType": 5125, "count": int(indices.size),
             "type": "SCALAR"}],
    }
    return document, blob


def cube_glb() -> bytes:
    """The cube as a valid binary glTF."""
    document, blob = _gltf_document(None, CUBE_VERTICES, CUBE_FACES)
    return pack_glb(document, blob)


def _glb_accessor_past_view() -> bytes:
    document, blob = _gltf_document(None, CUBE_VERTICES, CUBE_FACES)
    document["accessors"][0]["count"] = 100
    return pack_glb(document, blob)


def _gltf_missing_buffer(folder: Path) -> Path:
    document, _ = _gltf_document("cube.bin", CUBE_VERTICES, CUBE_FACES)
    path = Path(folder) / "missing_buffer.gltf"
    path.write_text(json.dumps(document))
    return path


def _directory(folder: Path) -> Path:
    path = Path(folder) / "folder.obj"
    path.mkdir()
    return path


def _missing(folder: Path) -> Path:
    return Path(folder) / "missing.obj"


_RANDOM = np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8).tobytes()
_TRIANGLE = "v 0 0 0\nv 1 0.3 0.2\nv 0.2 1 0.7\n"

BAD_CASES = {
    # Text that is not UTF-8 / ASCII text at all.
    "obj_utf16": (_text("utf16.obj", cube_obj_text(), "utf-16"), r"UTF-16"),
    "obj_random_bytes": (_bytes("random.obj", _RANDOM), r"binary|not (an OBJ|a text)"),
    "obj_nul_in_face": (_text("nul.obj", cube_obj_text().replace("f 1 3 2", "f 1 3\0 2")),
                        r"NUL byte.*line 9"),
    # Indices that point nowhere.
    "obj_index_zero": (_text("zero.obj", cube_obj_text().replace("f 1 3 2", "f 0 3 2")),
                       r"index 0 .*line 9.*start at 1"),
    "obj_index_zero_with_normals": (
        _text("zero_vn.obj", cube_obj_text(normals=True).replace("f 1//1 3//1", "f 0//1 3//1")),
        r"index 0 .*line 10.*start at 1"),
    "obj_index_past_count": (_text("past.obj", cube_obj_text().replace("f 1 3 2", "f 1 9 2")),
                             r"vertex 9 .*line 9.*only 8 vertices"),
    "obj_negative_out_of_range": (
        _text("negative.obj", cube_obj_text().replace("f 1 3 2", "f -1 -20 -2")),
        r"index -20 .*line 9.*only 8 vertices"),
    "obj_two_corner_face": (_text("two.obj", cube_obj_text().replace("f 1 3 2", "f 1 3")),
                            r"face on line 9 has 2 corners"),
    "obj_bad_number": (_text("word.obj", cube_obj_text().replace("v 1.0 0.0 0.0", "v 1.0 zero 0")),
                       r"'zero' on line 2 is not a number"),
    "obj_only_comments": (_text("comments.obj", "# nothing\n# here\n"), r"no vertex lines"),
    "obj_only_vertices": (_text("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"),
                          r"has no faces"),
    "obj_not_text": (_text("words.obj", "hello world\nthis is no mesh\n"),
                     r"no vertex lines"),
    # Files that disagree with their own headers, or stop short.
    "stl_count_lies": (_bytes("count.stl", _binary_stl(1000, 12)),
                       r"declares 1000 triangles.*684 bytes"),
    "stl_truncated": (_bytes("truncated.stl", _binary_stl(12, 12)[:-70]),
                      r"declares 12 triangles.*614 bytes"),
    "stl_ascii_truncated": (_text("half.stl", _ascii_stl()[:400]),
                            r"ASCII STL is truncated.*no 'endsolid'"),
    "stl_tiny": (_bytes("tiny.stl", b"sol"), r"too short|not an STL"),
    "ply_header_lies": (_text("lies.ply", _ply_ascii(8, 20)),
                        r"header declares 8 vertices and 20 faces.*20 lines"),
    "ply_more_vertices_declared": (_text("more.ply", _ply_ascii(12, 12)),
                                   r"header declares 12 vertices and 12 faces"),
    "ply_binary_truncated": (_bytes("truncated.ply", _ply_binary(cut=30)),
                             r"truncated|declares"),
    "ply_face_past_count": (
        _text("past.ply", _ply_ascii(8, 12, faces=np.where(CUBE_FACES == 6, 8, CUBE_FACES))),
        r"vertex 8 .*only 8 vertices|refer to vertex 8"),
    "ply_ascii_word": (_text("word.ply", _ply_ascii(8, 12).replace("\n1 0 0\n", "\n1 zero 0\n")),
                       r"'zero' on line 11 is not a number"),
    "ply_no_header_end": (_text("open.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"),
                          r"end_header"),
    "off_header_lies": (_text("lies.off", _off(8, 6, vertices=CUBE_VERTICES[:4],
                                               faces=CUBE_FACES[:6] % 4)),
                        r"header declares 8 vertices and 6 faces.*10"),
    "off_face_past_count": (
        _text("past.off", _off(8, 12, faces=np.where(CUBE_FACES == 6, 8, CUBE_FACES))),
        r"vertex 8 .*only 8 vertices"),
    "off_no_header": (_text("headless.off", "8 12 0\n0 0 0\n"), r"OFF"),
    "gltf_bad_json": (_text("model.gltf", '{"asset": {"version": "2.0"}, "meshes": [}'),
                      r"not valid JSON \(line 1 column 42"),
    "gltf_not_gltf": (_text("other.gltf", '{"hello": "world"}'), r"not a glTF"),
    "gltf_missing_buffer": (_gltf_missing_buffer, r"cube\.bin"),
    "glb_not_gltf": (_bytes("not.glb", b"PK\x03\x04" + _RANDOM[:400]), r"not a binary glTF"),
    "glb_accessor_past_view": (_bytes("accessor.glb", _glb_accessor_past_view()),
                               r"accessor 0 \(100 VEC3\) needs 1200 bytes of bufferView 0, "
                               r"which has 96"),
    "glb_truncated": (_bytes("truncated.glb", cube_glb()[:-40]), r"truncated"),
    # Geometry no rig can come from.
    "obj_repeated_triangle": (_text("repeated.obj", _TRIANGLE + "f 1 2 3\n" * 500),
                              r"flat|no volume"),
    "obj_two_triangles_repeated": (
        _text("crease.obj", _TRIANGLE + "v 0.5 0.5 -0.6\n" + "f 1 2 3\nf 1 2 4\n" * 250),
        r"only 2 distinct triangles \(500 faces.*no volume"),
    "obj_collinear": (_text("line.obj", "v 0 0 0\nv 1 1 1\nv 2 2 2\nv 3 3 3\nf 1 2 3\nf 2 3 4\n"),
                      r"flat|no volume|one line"),
    "obj_nan": (_text("nan.obj", cube_obj_text().replace("v 1.0 1.0 0.0", "v 1.0 nan 0.0")),
                r"NaN or infinite coordinates \(the first, number 3 counting from 1: "
                r"\(1.0, nan, 0.0\)\)"),
    "obj_inf": (_text("inf.obj", cube_obj_text().replace("v 1.0 1.0 0.0", "v 1.0 inf 0.0")),
                r"infinite"),
    "obj_1e300": (_text("huge.obj", cube_obj_text(1e300)), r"32-bit.*scale"),
    "obj_1e308": (_text("huger.obj", cube_obj_text(1e308)), r"32-bit.*scale"),
    "obj_1e-300": (_text("tiny.obj", cube_obj_text(1e-300)), r"32-bit.*scale"),
    # Not a file forcerig can read at all.
    "empty_obj": (_bytes("empty.obj", b""), r"empty"),
    "empty_stl": (_bytes("empty.stl", b""), r"empty"),
    "directory": (_directory, r"directory"),
    "missing": (_missing, r"no such file"),
    "unknown_suffix": (_text("mesh.xyz", "1 2 3\n"), r"unsupported file type"),
}


GOOD_CASES = {
    "obj_latin1_comment": _text("latin1.obj", cube_obj_text(comment="caf\xe9 \xa9 Z\xfcrich"),
                                "latin-1"),
    "obj_latin1_comment_normals": _text(
        "latin1_vn.obj", cube_obj_text(comment="caf\xe9 \xa9", normals=True), "latin-1"),
    "obj_utf8_bom": _text("bom.obj", "\ufeff" + cube_obj_text()),
    "obj_utf8_bom_normals": _text("bom_vn.obj", "\ufeff" + cube_obj_text(normals=True)),
    "obj_crlf": _text("crlf.obj", cube_obj_text(newline="\r\n")),
    "obj_crlf_normals": _text("crlf_vn.obj", cube_obj_text(newline="\r\n", normals=True)),
    "ply_ascii": _text("cube.ply", _ply_ascii(8, 12)),
    "ply_binary": _bytes("cube_binary.ply", _ply_binary()),
    "off": _text("cube.off", _off(8, 12)),
    "stl_binary": _bytes("cube.stl", _binary_stl(12, 12)),
    "stl_ascii": _text("cube_ascii.stl", _ascii_stl()),
    "stl_ascii_latin1_name": _text("cube_latin1.stl", _ascii_stl().replace("solid cube",
                                                                           "solid caf\xe9", 1),
                                   "latin-1"),
    "glb": _bytes("cube.glb", cube_glb()),
}
