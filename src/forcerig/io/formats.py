"""Read mesh files strictly: bytes, text decoding, and each format's header against its data.

trimesh parses the formats, but it guesses: a file that is not UTF-8 goes to a charset detector
(an optional dependency, so the user sees "No module named 'charset_normalizer'"), an OFF whose
header declares more vertices than it gives is read with its face lines as vertices, an OBJ face
index 0 is taken for a vertex, a PLY header that lies is followed as far as the data goes. Here
every file is read as bytes and checked first: text is decoded explicitly (UTF-8, with or without
a byte-order mark, else Latin-1, which OBJ comments and names written on Windows often are), binary
data where text belongs is refused, and each header is compared with the data it describes. What
reaches trimesh is a file it parses without guessing; what does not is an :class:`InputError`
naming the problem in words, with the line where there is one.
"""

from __future__ import annotations

import io
import json
import os
import re
import struct

from ..core.errors import InputError

#: Bytes a text mesh file may hold: tab, line feed, vertical tab, form feed, carriage return,
#: and everything from the space up (UTF-8 and Latin-1 text). Anything else is binary data.
_TEXT_BYTES = bytes([9, 10, 11, 12, 13]) + bytes(range(32, 256))


def read_bytes(path: str, source: str) -> bytes:
    """The whole file, or an :class:`InputError` saying why it cannot be read."""
    try:
        with open(path, "rb") as handle:
            return handle.read()
    except PermissionError:
        raise InputError("cannot be read: permission denied (check the file's permissions)",
                         source) from None
    except IsADirectoryError:
        raise InputError("is a directory, not a mesh file", source) from None
    except FileNotFoundError:
        raise InputError("no such file", source) from None
    except OSError as exc:
        raise InputError(f"cannot be read: {exc.strerror or exc}", source) from None


def _line_of(data: bytes, offset: int) -> int:
    return data.count(b"\n", 0, offset) + 1


def decode_text(data: bytes, kind: str, source: str) -> str:
    """Text of a text-format mesh file: UTF-8 (a byte-order mark dropped), else Latin-1.

    Raises
    ------
    InputError
        For UTF-16/32 text and for binary data (NUL or other control bytes), with the line.
    """
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise InputError(f"is UTF-16 text; {kind} files are read as ASCII, UTF-8 or Latin-1: "
                         "save it as UTF-8", source)
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    binary = data.translate(None, _TEXT_BYTES)
    if binary:
        at = data.find(binary[:1])
        what = "a NUL byte" if binary[:1] == b"\0" else f"the control byte 0x{binary[0]:02x}"
        raise InputError(f"has {what} on line {_line_of(data, at)}: binary data, not a text "
                         f"{kind} file", source)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        # Every byte is a Latin-1 character; mesh syntax is ASCII, so only comments and names
        # (object, group, material names) can hold the others.
        return data.decode("latin-1")


def strip_bom(data: bytes) -> bytes:
    return data[3:] if data.startswith(b"\xef\xbb\xbf") else data


# --------------------------------------------------------------------------------------------
# OBJ

def check_obj(text: str, source: str) -> None:
    """Refuse OBJ text whose face corners name vertices (or texture coordinates, normals) that
    do not exist: index 0 (OBJ counts from 1), a positive index past the count, a negative
    (relative) index reaching before the first; faces of fewer than 3 corners; corners that are
    not integers; and text without vertex lines. Line by line, naming the line at fault (the
    reader runs it only where :func:`forcerig.io.objtext.obj_faces_clean` finds something)."""
    counts = {"v": 0, "vt": 0, "vn": 0}
    totals = {"v": 0, "vt": 0, "vn": 0}
    lines = text.split("\n")  # as trimesh splits them (splitlines also breaks at \x85, \x0c)
    for line in lines:
        marker = line.split(None, 1)[0] if line[:1] == "v" and len(line) > 1 else ""
        if marker in totals:
            totals[marker] += 1
    if totals["v"] == 0:
        raise InputError("has no vertex lines ('v x y z'): it holds no mesh, only comments, "
                         "blank lines or other text", source)
    names = {"v": "vertex", "vt": "texture coordinate", "vn": "normal"}
    plural = {"v": "vertices", "vt": "texture coordinates", "vn": "normals"}
    kinds = ("v", "vt", "vn")
    for number, line in enumerate(lines, 1):
        head = line[:3]
        if head[:1] == "v":
            marker = line.split(None, 1)[0]
            if marker in counts:
                counts[marker] += 1
            continue
        if not (head[:1] == "f" and len(line) > 1 and line[1] in " \t"):
            continue
        body = line[2:].split("#", 1)[0]
        corners = body.split()
        if len(corners) < 3:
            raise InputError(f"face on line {number} has {len(corners)} corner"
                             f"{'' if len(corners) == 1 else 's'}; a face needs at least 3",
                             source)
        for corner in corners:
            for slot, text_index in enumerate(corner.split("/")[:3]):
                if not text_index:
                    if slot == 0:
                        raise InputError(f"face corner {corner!r} on line {number} has no "
                                         "vertex index", source)
                    continue
                try:
                    index = int(text_index)
                except ValueError:
                    raise InputError(f"face corner {corner!r} on line {number} is not an "
                                     "index ('v', 'v/vt', 'v//vn' or 'v/vt/vn')",
                                     source) from None
                kind = kinds[slot]
                if index == 0:
                    raise InputError(f"face {names[kind]} index 0 on line {number}: OBJ "
                                     "indices start at 1", source)
                if index > totals[kind]:
                    raise InputError(f"face refers to {names[kind]} {index} on line {number} "
                                     f"but the file has only {totals[kind]} {plural[kind]}",
                                     source)
                if index < 0 and -index > counts[kind]:
                    raise InputError(f"face {names[kind]} index {index} on line {number} "
                                     f"reaches before the first: only {counts[kind]} "
                                     f"{plural[kind]} precede it", source)


def check_obj_numbers(text: str, source: str) -> None:
    """Name the first ``v`` line whose coordinates are not numbers (after trimesh failed)."""
    for number, line in enumerate(text.split("\n"), 1):
        parts = line.split("#", 1)[0].split()
        if parts and parts[0] in ("v", "vt", "vn"):
            for token in parts[1:]:
                try:
                    float(token)
                except ValueError:
                    raise InputError(f"{token!r} on line {number} is not a number "
                                     f"(in {parts[0]!r} line {line.strip()[:60]!r})",
                                     source) from None


# --------------------------------------------------------------------------------------------
# OFF

_OFF_KEYWORD = re.compile(r"^(ST)?(C)?(N)?(4)?OFF")


def check_off(text: str, source: str) -> None:
    """Refuse OFF text that disagrees with its header: fewer or more data lines than the
    declared vertices and faces, vertex lines without three numbers, face lines that are not
    ``K i1 ... iK`` over existing vertices."""
    lines = []
    for number, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if line:
            lines.append((number, line))
    if not lines or not _OFF_KEYWORD.match(lines[0][1]):
        raise InputError("does not start with an OFF header (a line 'OFF'): not an OFF file",
                         source)
    keyword = _OFF_KEYWORD.match(lines[0][1])
    if keyword.group(4):
        raise InputError("is a 4-dimensional OFF file (4OFF): forcerig reads 3D meshes", source)
    rest = lines[0][1][keyword.end():].split()
    if rest and rest[0].upper() == "BINARY":
        raise InputError("is a binary OFF file: save it as text OFF (or PLY, OBJ)", source)
    if rest:
        count_number, count_text = lines[0][0], " ".join(rest)
        data = lines[1:]
    elif len(lines) > 1:
        count_number, count_text = lines[1]
        data = lines[2:]
    else:
        raise InputError("has an OFF header but no vertex and face counts", source)
    try:
        counts = [int(t) for t in count_text.split()]
        if len(counts) < 2 or min(counts) < 0:
            raise ValueError
    except ValueError:
        raise InputError(f"line {count_number} should give the vertex, face and edge counts "
                         f"('V F E'), found {count_text[:60]!r}", source) from None
    n_vertices, n_faces = counts[0], counts[1]
    expected = n_vertices + n_faces
    if len(data) != expected:
        raise InputError(
            f"the header declares {n_vertices} vertices and {n_faces} faces ({expected} lines) "
            f"but the file has {len(data)} lines of data after it: the file disagrees with "
            "its header (truncated, or damaged)", source)
    for k, (number, line) in enumerate(data[:n_vertices]):
        parts = line.split()
        try:
            if len(parts) < 3:
                raise ValueError
            [float(t) for t in parts[:3]]
        except ValueError:
            raise InputError(f"line {number} should be vertex {k} ('x y z'), found "
                             f"{line[:60]!r}", source) from None
    for number, line in data[n_vertices:]:
        parts = line.split()
        try:
            size = int(parts[0])
            corners = [int(t) for t in parts[1:size + 1]]
            if size < 1 or len(corners) != size:
                raise ValueError
        except ValueError:
            raise InputError(f"line {number} should be a face ('K i1 ... iK'), found "
                             f"{line[:60]!r}", source) from None
        for index in corners:
            if not 0 <= index < n_vertices:
                raise InputError(f"face on line {number} refers to vertex {index} but the file "
                                 f"has only {n_vertices} vertices (numbered from 0)", source)


# --------------------------------------------------------------------------------------------
# PLY

_PLY_SIZES = {"char": 1, "int8": 1, "uchar": 1, "uint8": 1, "short": 2, "int16": 2,
              "ushort": 2, "uint16": 2, "int": 4, "int32": 4, "uint": 4, "uint32": 4,
              "float": 4, "float32": 4, "double": 8, "float64": 8}


def check_ply(data: bytes, source: str) -> dict:
    """Refuse a PLY file whose header is malformed or disagrees with its data.

    Returns
    -------
    counts : dict of str to int
        The declared count of each element (``vertex``, ``face``, ...), to check what trimesh
        read against.
    ascii_body : str or None
        The data after the header of an ASCII PLY (to name a line trimesh cannot parse).
    """
    if not data.startswith(b"ply") or data[3:4] not in (b"\n", b"\r"):
        raise InputError("does not start with 'ply': not a PLY file", source)
    end = re.search(rb"(^|\n)end_header[ \t]*\r?\n", data)
    if end is None:
        raise InputError("the PLY header has no 'end_header' line: the file is truncated or "
                         "not a PLY file", source)
    header = data[:end.start()].decode("latin-1").splitlines()
    body = data[end.end():]
    fmt = None
    elements = []  # (name, count, fixed bytes per record, [(count size, item size, name)])
    for number, line in enumerate(header, 1):
        parts = line.split()
        if not parts or parts[0] in ("ply", "comment", "obj_info"):
            continue
        if parts[0] == "format":
            if len(parts) < 2 or parts[1] not in ("ascii", "binary_little_endian",
                                                  "binary_big_endian"):
                raise InputError(f"PLY header line {number} names an unknown format: "
                                 f"{line.strip()[:60]!r}", source)
            fmt = parts[1]
        elif parts[0] == "element":
            try:
                count = int(parts[2])
                if count < 0:
                    raise ValueError
            except (IndexError, ValueError):
                raise InputError(f"PLY header line {number} should be 'element NAME COUNT', "
                                 f"found {line.strip()[:60]!r}", source) from None
            elements.append([parts[1], count, 0, []])
        elif parts[0] == "property":
            if not elements:
                raise InputError(f"PLY header line {number} gives a property before any "
                                 "element", source)
            if len(parts) >= 5 and parts[1] == "list" and parts[2] in _PLY_SIZES \
                    and parts[3] in _PLY_SIZES:
                elements[-1][3].append((_PLY_SIZES[parts[2]], _PLY_SIZES[parts[3]], parts[4]))
            elif len(parts) >= 3 and parts[1] in _PLY_SIZES:
                elements[-1][2] += _PLY_SIZES[parts[1]]
            else:
                raise InputError(f"PLY header line {number} is not a property this reader "
                                 f"knows: {line.strip()[:60]!r}", source)
        else:
            raise InputError(f"PLY header line {number} is not a header line: "
                             f"{line.strip()[:60]!r}", source)
    if fmt is None:
        raise InputError("the PLY header has no 'format' line", source)
    counts = {name: count for name, count, _, _ in elements}
    declared = _declared(counts)
    if fmt == "ascii":
        text = body.decode("latin-1")
        lines = sum(1 for line in text.splitlines() if line.strip())
        expected = sum(counts.values())
        if lines != expected:
            raise InputError(f"the header declares {declared} ({expected} lines) but the file "
                             f"has {lines} lines of data after it: the file disagrees with its "
                             "header (truncated, or damaged)", source)
    else:
        least = 0
        for name, count, fixed, lists in elements:
            per = fixed
            for count_size, item_size, list_name in lists:
                # A face is at least a triangle; other lists may be empty.
                shortest = 3 if list_name in ("vertex_indices", "vertex_index") else 0
                per += count_size + shortest * item_size
            least += count * per
        if len(body) < least:
            raise InputError(f"is truncated: the header declares {declared}, which need at "
                             f"least {least} bytes of data, but the file has {len(body)}",
                             source)
        return counts, None
    return counts, (len(header) + 2, text)  # the header lines, then end_header


def check_ply_numbers(ascii_body, source: str) -> None:
    """Name the first line of an ASCII PLY's data holding a word that is not a number (after
    trimesh failed on it)."""
    first_line, text = ascii_body
    for number, line in enumerate(text.split("\n"), first_line):
        for token in line.split():
            try:
                float(token)
            except ValueError:
                raise InputError(f"{token[:30]!r} on line {number} is not a number (in "
                                 f"{line.strip()[:60]!r})", source) from None


def _declared(counts: dict) -> str:
    words = {"vertex": "vertices", "face": "faces"}
    shown = [f"{counts[name]} {words[name]}" for name in ("vertex", "face") if name in counts]
    shown += [f"{count} {name} elements" for name, count in counts.items() if name not in words]
    return " and ".join(shown) if len(shown) <= 2 else ", ".join(shown)


# --------------------------------------------------------------------------------------------
# STL

def check_stl(data: bytes, source: str) -> bytes:
    """The STL's bytes, for trimesh: a binary STL whose size matches its triangle count, or
    ASCII STL text (as UTF-8). Anything else is refused, with the sizes that disagree."""
    count = struct.unpack("<I", data[80:84])[0] if len(data) >= 84 else None
    if count is not None and len(data) == 84 + 50 * count:
        return data
    if data.lstrip()[:5].lower() == b"solid":
        text = decode_text(data, "ASCII STL", source)
        if "facet" in text or count is None:
            _check_ascii_stl(text, source)
            return text.encode("utf-8")
    if count is None:
        raise InputError(f"is too short for a binary STL ({len(data)} bytes, less than its "
                         "84-byte header) and is not ASCII STL ('solid ...'): not an STL file",
                         source)
    raise InputError(f"the binary STL header declares {count} triangles, which take "
                     f"{84 + 50 * count} bytes, but the file has {len(data)} bytes: it is "
                     "truncated, damaged, or not an STL file", source)


def _check_ascii_stl(text: str, source: str) -> None:
    """Refuse ASCII STL text that stops short: every ``facet`` needs its ``endfacet`` and three
    ``vertex`` lines, and the solid its ``endsolid``."""
    words = re.findall(r"^\s*(facet|endfacet|vertex|endsolid)\b", text.lower(), re.MULTILINE)
    facets, ends = words.count("facet"), words.count("endfacet")
    vertices = words.count("vertex")
    if facets != ends or vertices != 3 * facets or "endsolid" not in words:
        raise InputError(f"the ASCII STL is truncated or damaged: {facets} 'facet' lines, "
                         f"{ends} 'endfacet', {vertices} 'vertex' (3 a facet) and "
                         f"{'an' if 'endsolid' in words else 'no'} 'endsolid'", source)


# --------------------------------------------------------------------------------------------
# glTF

def parse_gltf_json(text: str, source: str, chunk: bool) -> dict:
    """The glTF JSON document of ``text`` (a ``.gltf`` file, or a ``.glb``'s JSON chunk when
    ``chunk``), once it parses and names glTF 2.0 in its ``asset``."""
    where = "its JSON chunk" if chunk else "its JSON"
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{'its JSON chunk is' if chunk else 'is'} not valid JSON (line "
                         f"{exc.lineno} column {exc.colno}: {exc.msg}): the file is damaged or "
                         "not glTF", source) from None
    except RecursionError:
        raise InputError(f"{where} nests too deeply to be glTF", source) from None
    if not isinstance(document, dict) or not isinstance(document.get("asset"), dict):
        raise InputError(f"is not a glTF file ({where} has no 'asset' object)", source)
    version = str(document["asset"].get("version", ""))
    if not version.startswith("2"):
        raise InputError(f"is glTF version {version or '(none)'!r}; forcerig reads glTF 2.0",
                         source)
    return document


def _check_uris(document: dict, folder: str, source: str) -> None:
    """Refuse a glTF whose buffer files (the geometry) are missing; a missing image only
    loses a texture, which trimesh reads past."""
    for key, what in (("buffers", "buffer"),):
        entries = document.get(key, [])
        for entry in entries if isinstance(entries, list) else []:
            uri = entry.get("uri") if isinstance(entry, dict) else None
            if not isinstance(uri, str) or uri.startswith("data:"):
                continue
            from urllib.parse import unquote

            target = os.path.join(folder, unquote(uri))
            if not os.path.isfile(target):
                raise InputError(f"refers to the {what} file {uri!r}, which is missing (looked "
                                 f"for {target!r})", source)


_COMPONENT_BYTES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_TYPE_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9,
                    "MAT4": 16}


def _check_views(document: dict, buffer_bytes: dict, source: str) -> None:
    """Refuse accessors that read past their bufferView, and bufferViews past their buffer
    (``buffer_bytes``: the bytes each buffer really holds, where known)."""
    def entries(key):
        value = document.get(key, [])
        return value if isinstance(value, list) else []

    buffers, views = entries("buffers"), entries("bufferViews")
    try:
        for b, buffer in enumerate(buffers):
            declared = int(buffer.get("byteLength", 0))
            if b in buffer_bytes and declared > buffer_bytes[b]:
                raise InputError(f"buffer {b} declares {declared} bytes but holds "
                                 f"{buffer_bytes[b]}: the file is truncated or damaged", source)
        for v, view in enumerate(views):
            b = int(view["buffer"])
            end = int(view.get("byteOffset", 0)) + int(view["byteLength"])
            size = int(buffers[b].get("byteLength", 0))
            if end > size:
                raise InputError(f"bufferView {v} ends at byte {end} of buffer {b}, which has "
                                 f"{size}: the file disagrees with itself", source)
        for a, accessor in enumerate(entries("accessors")):
            if "bufferView" not in accessor:
                continue
            view = views[int(accessor["bufferView"])]
            element = (_COMPONENT_BYTES[int(accessor["componentType"])]
                       * _TYPE_COMPONENTS[accessor["type"]])
            count = int(accessor["count"])
            stride = int(view.get("byteStride", element))
            need = int(accessor.get("byteOffset", 0)) + (count - 1) * stride + element \
                if count > 0 else 0
            if need > int(view["byteLength"]):
                raise InputError(f"accessor {a} ({count} {accessor['type']}) needs {need} bytes "
                                 f"of bufferView {accessor['bufferView']}, which has "
                                 f"{view['byteLength']}: the file disagrees with itself", source)
    except InputError:
        raise
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        raise InputError(f"has a malformed buffer, bufferView or accessor entry "
                         f"({type(exc).__name__}: {exc})", source) from None


def _external_buffer_sizes(document: dict, folder: str) -> dict:
    from urllib.parse import unquote

    sizes = {}
    buffers = document.get("buffers", [])
    for b, buffer in enumerate(buffers if isinstance(buffers, list) else []):
        uri = buffer.get("uri") if isinstance(buffer, dict) else None
        if isinstance(uri, str) and not uri.startswith("data:"):
            target = os.path.join(folder, unquote(uri))
            if os.path.isfile(target):
                sizes[b] = os.path.getsize(target)
    return sizes


def check_gltf(data: bytes, path: str, source: str) -> bytes:
    """The glTF JSON as UTF-8 bytes, once it parses, names glTF 2.0 and its files exist."""
    text = decode_text(data, "glTF", source)
    document = parse_gltf_json(text, source, False)
    folder = os.path.dirname(os.path.abspath(path))
    _check_uris(document, folder, source)
    _check_views(document, _external_buffer_sizes(document, folder), source)
    return text.encode("utf-8")


def check_glb(data: bytes, path: str, source: str) -> bytes:
    """A binary glTF's bytes, once its header, chunk lengths and JSON are consistent
    (:func:`forcerig.export.gltf.parse_glb`) and its buffers hold what its accessors read."""
    from ..export.gltf import parse_glb

    document, blob = parse_glb(data, source)
    folder = os.path.dirname(os.path.abspath(path))
    _check_uris(document, folder, source)
    sizes = _external_buffer_sizes(document, folder)
    if blob and 0 not in sizes:
        sizes[0] = len(blob)  # the first buffer, without a uri, is the BIN chunk
    buffers = document.get("buffers")
    if isinstance(buffers, list) and buffers and isinstance(buffers[0], dict) \
            and "uri" not in buffers[0]:
        sizes.setdefault(0, 0)
    _check_views(document, sizes, source)
    return data


# --------------------------------------------------------------------------------------------

def trimesh_load(data: bytes, file_type: str, path: str, source: str, **kwargs):
    """trimesh's reading of ``data`` (already checked), with files it refers to (materials,
    textures, buffers) resolved next to ``path`` and material text decoded as above."""
    import trimesh
    from trimesh.resolvers import FilePathResolver

    class _Resolver(FilePathResolver):
        def get(self, name):
            blob = super().get(name)
            if str(name).lower().endswith(".mtl") and isinstance(blob, bytes):
                try:
                    blob = decode_text(blob, "MTL", name).encode("utf-8")
                except InputError:
                    blob = b""  # a binary .mtl: read the mesh without its materials
            return blob

    resolver = _Resolver(os.path.abspath(path))
    try:
        return trimesh.load(io.BytesIO(data), file_type=file_type, resolver=resolver, **kwargs)
    except FileNotFoundError as exc:
        raise InputError(f"refers to a file that is missing ({exc})", source) from None
    except ModuleNotFoundError as exc:
        from ..core.errors import MissingDependencyError

        raise MissingDependencyError(f"reading it needs the Python package {exc.name!r}: "
                                     f"pip install {exc.name}", source) from None
    except InputError:
        raise
    except Exception as exc:  # trimesh raises many kinds; all mean "cannot read"
        raise InputError(f"cannot read mesh ({type(exc).__name__}: {exc})", source) from None
