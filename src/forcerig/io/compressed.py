"""Compressed glTF geometry, decoded into plain buffers before the mesh is read.

Two glTF extensions store geometry compressed, so that a reader without a decoder finds
accessors with no data (all vertices at the origin):

``KHR_draco_mesh_compression``
    Google's Draco: a primitive's attributes and indices in one Draco buffer; decoded with
    DracoPy (Google's Draco library; a wheel of about 8 MB).
``EXT_meshopt_compression`` (and its ratified form ``KHR_meshopt_compression``)
    meshoptimizer's codecs: a bufferView's bytes encoded in another buffer, optionally
    filtered (octahedral normals, quaternions, exponents); decoded with the ``meshopt``
    package (meshoptimizer's decoder, a wheel of 0.2 MB; the choice is measured in
    ``benchmarks/RESULTS.md``).

Both are optional dependencies (``pip install 'forcerig[compressed]'``); a file that needs a
missing one is refused with the extension named and the command that installs its decoder.
:func:`decompress_gltf` rewrites a document into one that uses neither: every bufferView in
one binary chunk, Draco primitives given plain accessors; a document without them is returned
as it was (so every other file is read exactly as before).

References
----------
.. [1] The Khronos Group. KHR_draco_mesh_compression (glTF 2.0 extension), 2019.
.. [2] A. Kapoulkine. EXT_meshopt_compression (glTF 2.0 extension), 2020.
"""

from __future__ import annotations

import copy

import numpy as np

from ..core.errors import InputError, MissingDependencyError, quote_name
from .formats import MAX_FILE_BYTES, data_uri_bytes, read_bytes, resource_path
from .glb import COMPONENT_DTYPE, TYPE_WIDTH

__all__ = ["DRACO", "MESHOPT", "compression_of", "decompress_gltf"]

DRACO = "KHR_draco_mesh_compression"
MESHOPT = "EXT_meshopt_compression"
#: The names meshoptimizer's codecs go by in glTF (the vendor extension and the KHR one).
MESHOPT_NAMES = (MESHOPT, "KHR_meshopt_compression")

#: The most bytes a meshopt bufferView may decode to per byte it holds: the vertex codec's
#: best case is 64 (a block of zero deltas, two header bits per 16 bytes), the index codec's
#: 12. A view declaring more is a header lie, refused before anything is allocated.
_MESHOPT_MAX_RATIO = 256

_INSTALL = {
    DRACO: ("Draco-compressed geometry", "DracoPy"),
    MESHOPT: ("meshoptimizer-compressed buffers", "meshopt"),
}


def _needs(extension: str, source: str):
    name = MESHOPT if extension in MESHOPT_NAMES else extension
    what, package = _INSTALL[name]
    return MissingDependencyError(
        f"needs the glTF extension {extension} ({what}), which forcerig reads with the Python "
        f"package {package}: pip install {package} (or pip install 'forcerig[compressed]')",
        source)


def _extension(item, names):
    extensions = item.get("extensions") if isinstance(item, dict) else None
    if not isinstance(extensions, dict):
        return None, None
    for name in names:
        if isinstance(extensions.get(name), dict):
            return name, extensions[name]
    return None, None


def _list(document, key):
    value = document.get(key)
    return value if isinstance(value, list) else []


def compression_of(document: dict) -> list:
    """The compression extensions a glTF document's geometry uses (``[]`` for none)."""
    found = []
    for view in _list(document, "bufferViews"):
        name, _ = _extension(view, MESHOPT_NAMES)
        if name and name not in found:
            found.append(name)
    for mesh in _list(document, "meshes"):
        for primitive in _list(mesh, "primitives") if isinstance(mesh, dict) else []:
            if _extension(primitive, (DRACO,))[0] and DRACO not in found:
                found.append(DRACO)
    return found


def _buffers(document: dict, blob, folder: str, source: str) -> list:
    """Each buffer's bytes (None for one without data: a meshopt fallback), read as every
    input is (files in the model's folder only, strict ``data:`` URIs)."""
    out = []
    for b, buffer in enumerate(_list(document, "buffers")):
        uri = buffer.get("uri") if isinstance(buffer, dict) else None
        if uri is None:
            out.append(blob if b == 0 and blob is not None else None)
        elif not isinstance(uri, str):
            raise InputError(f"buffer {b} has a uri that is not a string", source)
        elif uri[:5].lower() == "data:":
            out.append(data_uri_bytes(uri, source, f"buffer {b}"))
        else:
            path = resource_path(uri, folder, source, f"buffer {b}")
            out.append(read_bytes(path, f"{source}: buffer {b} file {quote_name(uri)}",
                                  what="buffer file"))
    return out


def _whole(value, what: str, source: str, low: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise InputError(f"{what} is {value!r}, not a whole number"
                         f"{' of at least ' + str(low) if low else ''}", source)
    return value


def _slice(buffers: list, index, offset, length, what: str, source: str) -> bytes:
    index = _whole(index, f"{what}'s buffer", source)
    offset = _whole(offset, f"{what}'s byteOffset", source)
    length = _whole(length, f"{what}'s byteLength", source)
    if index >= len(buffers):
        raise InputError(f"{what} refers to buffer {index}, but the file has {len(buffers)}",
                         source)
    data = buffers[index]
    if data is None:
        raise InputError(f"{what} reads buffer {index}, which holds no data (a meshopt "
                         "fallback buffer)", source)
    if offset + length > len(data):
        raise InputError(f"{what} reads bytes {offset} to {offset + length} of buffer {index}, "
                         f"which holds {len(data)}", source)
    return data[offset:offset + length]


def _meshopt_view(view: dict, extension: dict, buffers: list, what: str, source: str):
    try:
        import meshopt  # optional dependency (the "compressed" extra)
    except ImportError:
        raise _needs(MESHOPT, source) from None
    count = _whole(extension.get("count"), f"{what}'s count", source, 1)
    stride = _whole(extension.get("byteStride"), f"{what}'s byteStride", source, 1)
    mode = extension.get("mode")
    filter_ = extension.get("filter", "NONE")
    if mode not in ("ATTRIBUTES", "TRIANGLES", "INDICES"):
        raise InputError(f"{what} has meshopt mode {mode!r}, not ATTRIBUTES, TRIANGLES or "
                         "INDICES", source)
    if filter_ not in ("NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL", "COLOR"):
        raise InputError(f"{what} has meshopt filter {filter_!r}, which forcerig does not know",
                         source)
    data = _slice(buffers, extension.get("buffer"), extension.get("byteOffset", 0),
                  extension.get("byteLength"), what, source)
    size = count * stride
    if size > min(MAX_FILE_BYTES, _MESHOPT_MAX_RATIO * len(data) + (1 << 16)):
        raise InputError(f"{what} declares {count} elements of {stride} bytes from "
                         f"{len(data)} compressed bytes, more than meshopt can hold: the file "
                         "disagrees with itself", source)
    try:
        decoded = meshopt.decode_gltf_buffer(data, count, stride, mode,
                                             None if filter_ == "NONE" else filter_)
    except ValueError as exc:
        raise InputError(f"{what}'s meshopt data cannot be decoded ({exc})", source) from None
    decoded = np.ascontiguousarray(decoded).tobytes()
    length = view.get("byteLength")
    if isinstance(length, int) and not isinstance(length, bool) and length < len(decoded):
        decoded = decoded[:length]
    return decoded


def _draco_primitive(document, primitive, extension, views: list, what: str, source: str):
    """Decode one Draco primitive: new views appended to ``views``, its accessors pointed at
    them, the extension removed."""
    try:
        import DracoPy  # optional dependency (the "compressed" extra)
    except ImportError:
        raise _needs(DRACO, source) from None
    index = _whole(extension.get("bufferView"), f"{what}'s Draco bufferView", source)
    if index >= len(views):
        raise InputError(f"{what}'s Draco data is in bufferView {index}, but the file has "
                         f"{len(views)}", source)
    try:
        decoded = DracoPy.decode(bytes(views[index]))
    except Exception as exc:  # DracoPy raises its own kinds for data that is not Draco
        raise InputError(f"{what}'s Draco data cannot be decoded ({type(exc).__name__}: "
                         f"{exc})", source) from None
    accessors = _list(document, "accessors")

    def accessor(key, role):
        a = _whole(key, f"{what}'s {role} accessor", source)
        if a >= len(accessors) or not isinstance(accessors[a], dict):
            raise InputError(f"{what}'s {role} is accessor {a}, which the file lacks", source)
        return accessors[a]

    def place(target, values, role):
        dtype = COMPONENT_DTYPE.get(target.get("componentType"))
        width = TYPE_WIDTH.get(target.get("type"))
        if dtype is None or width is None:
            raise InputError(f"{what}'s {role} accessor has an unknown component type or type",
                             source)
        values = np.asarray(values)
        values = values.reshape(len(values), -1) if values.ndim else values.reshape(1, 1)
        if width != values.shape[1]:
            raise InputError(f"{what}'s {role} holds {values.shape[1]} numbers a vertex in its "
                             f"Draco data but its accessor says {width}", source)
        if np.issubdtype(dtype, np.integer) and np.issubdtype(values.dtype, np.floating) \
                and target.get("normalized"):
            # Draco hands normalised integers back as floats in [0, 1] (or [-1, 1]).
            values = np.round(values * np.iinfo(dtype).max)
        data = np.ascontiguousarray(values, dtype=np.dtype(dtype).newbyteorder("<"))
        target.pop("sparse", None)
        target.update(bufferView=len(views), byteOffset=0, count=int(data.size // width))
        views.append(data.tobytes())

    mode = primitive.get("mode", 4)
    faces = getattr(decoded, "faces", None)
    if primitive.get("indices") is not None:
        if faces is None:
            raise InputError(f"{what} has indices but its Draco data holds points only", source)
        place(accessor(primitive["indices"], "indices"), np.asarray(faces).reshape(-1, 1),
              "indices")
    elif mode == 4 and faces is not None and len(faces):
        raise InputError(f"{what}'s Draco data has triangles but the primitive no indices "
                         "accessor", source)
    attributes = extension.get("attributes")
    if not isinstance(attributes, dict):
        raise InputError(f"{what}'s Draco extension has no attributes object", source)
    for name, unique_id in attributes.items():
        key = primitive.get("attributes", {}).get(name)
        if key is None:
            continue  # decoded but not named by the primitive: nothing reads it
        found = decoded.get_attribute_by_unique_id(_whole(unique_id, f"{what}'s Draco id of "
                                                          f"{name}", source))
        if found is None or found.get("data") is None:
            raise InputError(f"{what}'s Draco data has no attribute {unique_id} ({name})",
                             source)
        place(accessor(key, name), found["data"], name)
    del primitive["extensions"][DRACO]
    if not primitive["extensions"]:
        del primitive["extensions"]


def decompress_gltf(document: dict, blob, folder: str, source: str) -> tuple[dict, bytes]:
    """A glTF document and binary chunk without compressed geometry.

    Parameters
    ----------
    document : dict
        The glTF JSON, as checked by :func:`forcerig.io.formats.check_glb` (or ``check_gltf``).
    blob : bytes or None
        The GLB's binary chunk (None for a ``.gltf``).
    folder : str
        The model's folder: external buffers are read from it and below only.
    source : str
        The file's name, for messages.

    Returns
    -------
    document : dict
        The same document when it uses no compression; else a copy whose buffers are one
        binary chunk, with no ``KHR_draco_mesh_compression`` nor ``EXT_meshopt_compression``.
    blob : bytes
        Its binary chunk.

    Raises
    ------
    MissingDependencyError
        The decoder the file needs is not installed (the message names the extension and the
        ``pip install`` that brings it).
    InputError
        Compressed data that does not decode, or declares more than it can hold.
    """
    used = compression_of(document)
    if not used:
        return document, blob
    document = copy.deepcopy(document)
    buffers = _buffers(document, blob, folder, source)
    views = []
    for v, view in enumerate(_list(document, "bufferViews")):
        what = f"bufferView {v}"
        if not isinstance(view, dict):
            raise InputError(f"{what} is not a JSON object", source)
        name, extension = _extension(view, MESHOPT_NAMES)
        if name is not None:
            views.append(_meshopt_view(view, extension, buffers, what, source))
        else:
            views.append(_slice(buffers, view.get("buffer"), view.get("byteOffset", 0),
                                view.get("byteLength"), what, source))
    for m, mesh in enumerate(_list(document, "meshes")):
        for p, primitive in enumerate(_list(mesh, "primitives") if isinstance(mesh, dict) else []):
            name, extension = _extension(primitive, (DRACO,))
            if name is not None:
                _draco_primitive(document, primitive, extension, views,
                                 f"mesh {m} primitive {p}", source)
    chunks, at, new_views = [], 0, []
    old_views = _list(document, "bufferViews")
    for v, data in enumerate(views):
        pad = -at % 8
        chunks.append(b"\0" * pad)
        at += pad
        entry = {"buffer": 0, "byteOffset": at, "byteLength": len(data)}
        if v < len(old_views):
            for key in ("byteStride", "target", "name"):
                if key in old_views[v]:
                    entry[key] = old_views[v][key]
            name, extension = _extension(old_views[v], MESHOPT_NAMES)
            if name is not None and extension.get("mode") == "ATTRIBUTES" \
                    and "byteStride" in extension:
                entry["byteStride"] = extension["byteStride"]
        new_views.append(entry)
        chunks.append(bytes(data))
        at += len(data)
    blob = b"".join(chunks)
    document["bufferViews"] = new_views
    document["buffers"] = [{"byteLength": len(blob)}]
    for image in _list(document, "images"):
        if isinstance(image, dict) and "bufferView" in image:
            image.pop("uri", None)
    for key in ("extensionsUsed", "extensionsRequired"):
        if isinstance(document.get(key), list):
            kept = [e for e in document[key] if e != DRACO and e not in MESHOPT_NAMES]
            if kept:
                document[key] = kept
            else:
                del document[key]
    return document, blob

