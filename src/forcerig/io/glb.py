"""The glTF 2.0 binary container: its chunks, accessors and node transforms, in one place.

Every reader of ``.glb`` bytes in forcerig goes through :func:`parse_glb` and
:func:`read_accessor`: our own rigs (:func:`forcerig.export.read_glb`), artists' rigs
(:func:`forcerig.evaluate.read_reference_glb`) and the viewer's page. The JSON chunk is parsed
with the standard ``json`` module rather than pygltflib's dataclass decoding: over the 56
``.glb`` files of ``../shared/data/rigged*`` that takes 0.8 ms a file against pygltflib's
220 ms (``python benchmarks/bench_glb_read.py``). pygltflib builds the files we write.

References
----------
.. [1] The Khronos Group. glTF 2.0 Specification, §4.4 (binary glTF layout), §5.1 (accessors),
   §5.25 (nodes and their transforms).
"""

from __future__ import annotations

import json
import struct

import numpy as np

from ..core.errors import InputError

__all__ = ["COMPONENT_DTYPE", "TYPE_WIDTH", "node_matrix", "pack_glb", "parse_glb",
           "read_accessor", "unique_names"]

#: glTF component type codes to numpy dtypes (little-endian in the file).
COMPONENT_DTYPE = {
    5120: np.int8,
    5121: np.uint8,
    5122: np.int16,
    5123: np.uint16,
    5125: np.uint32,
    5126: np.float32,
}
#: Numbers per element of each accessor type.
TYPE_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}

_JSON_CHUNK = 0x4E4F534A
_BIN_CHUNK = 0x004E4942


def parse_glb(data: bytes, source: str) -> tuple[dict, bytes]:
    """The JSON document and the binary chunk of a glTF binary.

    Parameters
    ----------
    data : bytes
        The whole file.
    source : str
        The file's name, for error messages.

    Returns
    -------
    document : dict
        The JSON chunk, parsed.
    blob : bytes
        The first ``BIN`` chunk (empty when there is none).

    Raises
    ------
    InputError
        Not a glTF 2.0 binary, truncated, its first chunk not JSON, or JSON that does not
        parse or name glTF 2.0 in its ``asset``; the message says which, with the sizes.
    """
    from .formats import decode_text, parse_gltf_json

    if data[:4] != b"glTF":
        raise InputError("is not a binary glTF file (it does not start with 'glTF')", source)
    if len(data) < 20:
        raise InputError(f"is truncated: {len(data)} bytes, less than a binary glTF's headers",
                         source)
    version, declared = struct.unpack("<II", data[4:12])
    if version != 2:
        raise InputError(f"is binary glTF version {version}; forcerig reads glTF 2.0", source)
    if declared > len(data):
        raise InputError(f"is truncated: its header declares {declared} bytes but the file "
                         f"has {len(data)}", source)
    length, kind = struct.unpack("<I4s", data[12:20])
    if kind != b"JSON":
        raise InputError("is not a valid binary glTF file (its first chunk is not JSON)",
                         source)
    if 20 + length > len(data):
        raise InputError(f"is truncated: its JSON chunk declares {length} bytes but the file "
                         f"ends {len(data) - 20} bytes after its start", source)
    text = decode_text(data[20:20 + length].rstrip(b" \0"), "glTF", source)
    document = parse_gltf_json(text, source, True)
    blob, found = b"", False
    at = 20 + length
    while at + 8 <= declared:
        chunk, kind = struct.unpack("<I4s", data[at:at + 8])
        if at + 8 + chunk > len(data):
            raise InputError(f"is truncated: a chunk at byte {at} declares {chunk} bytes but "
                             f"the file ends {len(data) - at - 8} bytes after it", source)
        if kind == b"BIN\0" and not found:
            blob, found = data[at + 8:at + 8 + chunk], True
        at += 8 + chunk
    return document, blob


def pack_glb(document: dict, blob: bytes = b"") -> bytes:
    """A glTF binary of a JSON document and a binary chunk (both padded to 4 bytes).

    Parameters
    ----------
    document : dict
        The glTF JSON.
    blob : bytes
        The ``BIN`` chunk; none is written when empty.

    Returns
    -------
    bytes
    """
    text = json.dumps(document, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), _JSON_CHUNK) + text
    if blob:
        blob = bytes(blob) + b"\0" * (-len(blob) % 4)
        chunks += struct.pack("<II", len(blob), _BIN_CHUNK) + blob
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


def read_accessor(document: dict, blob: bytes, index: int) -> np.ndarray:
    """Decode an accessor of the binary chunk.

    Parameters
    ----------
    document : dict
        The glTF JSON (:func:`parse_glb`).
    blob : bytes
        The binary chunk.
    index : int
        The accessor.

    Returns
    -------
    (count, width) or (count,) ndarray
        ``(count,)`` for scalars. float64 for floats and normalised integers (scaled to [0, 1]
        or [-1, 1]), int64 for other integers; zeros for an accessor without a bufferView.

    Raises
    ------
    ValueError
        The accessor runs past its bufferView or the buffer, or is sparse.
    KeyError, IndexError
        A malformed accessor or bufferView entry.
    """
    accessor = document["accessors"][index]
    width = TYPE_WIDTH[accessor["type"]]
    dtype = np.dtype(COMPONENT_DTYPE[accessor["componentType"]]).newbyteorder("<")
    count = int(accessor["count"])
    normalized = bool(accessor.get("normalized"))
    if accessor.get("sparse") is not None:
        raise ValueError(f"accessor {index} is sparse; forcerig does not read sparse accessors")
    if accessor.get("bufferView") is None:
        out = np.zeros((count, width), dtype=dtype)
    else:
        view = document["bufferViews"][accessor["bufferView"]]
        view_start = view.get("byteOffset") or 0
        start = view_start + (accessor.get("byteOffset") or 0)
        element = dtype.itemsize * width
        stride = view.get("byteStride") or element
        end = start + stride * (count - 1) + element if count else start
        if end > len(blob) or end - view_start > view["byteLength"]:
            raise ValueError(f"accessor {index} runs past its buffer")
        raw = np.frombuffer(blob, dtype=np.uint8, count=end - start, offset=start)
        if stride == element:
            out = raw.view(dtype).reshape(count, width)
        else:
            padded = np.zeros(stride * count, dtype=np.uint8)
            padded[: len(raw)] = raw
            out = padded.reshape(count, stride)[:, :element].copy().view(dtype).reshape(count, width)
    out = out.astype(np.float64 if dtype.kind == "f" or normalized else np.int64)
    if normalized and dtype.kind in "ui":
        out = out / float(np.iinfo(dtype).max)
    return out[:, 0] if width == 1 else out


def node_matrix(node: dict) -> np.ndarray:
    """``(4, 4) float64`` local transform of a glTF node: its ``matrix`` (column-major in the
    file), else ``T R S`` from its translation, rotation (an ``xyzw`` unit quaternion) and
    scale."""
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
    t = np.array(node.get("translation", (0.0, 0.0, 0.0)), dtype=np.float64)
    x, y, z, w = node.get("rotation", (0.0, 0.0, 0.0, 1.0))
    s = np.array(node.get("scale", (1.0, 1.0, 1.0)), dtype=np.float64)
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    out = np.eye(4)
    out[:3, :3] = r * s[None, :]
    out[:3, 3] = t
    return out


def unique_names(names: list[str], n: int) -> list[str]:
    """``n`` distinct node names: ``names[i]``, else ``joint_NN``; repeats get ``.1``, ``.2``."""
    out, seen = [], set()
    for i in range(n):
        name = names[i] if i < len(names) and names[i] else f"joint_{i:02d}"
        base, k = name, 1
        while name in seen:
            name = f"{base}.{k}"
            k += 1
        seen.add(name)
        out.append(name)
    return out
