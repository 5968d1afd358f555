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

import base64
import binascii
import contextlib
import errno
import io
import logging
import os
import re
import stat
import struct
import warnings
from urllib.parse import unquote

from ..core.errors import InputError, InputWarning, MissingDependencyError, quote_name
from .glb import parse_glb
from .text import decode_text, line_of, parse_gltf_json, strip_bom



#: The largest file forcerig reads (bytes): a bigger one is refused before it is read. A
#: 2-million-triangle OBJ is about 0.1 GB, a textured GLB of that size well under 1 GB.
MAX_FILE_BYTES = 2 * 2**30

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


def _size_text(size: int) -> str:
    if size >= 2**30:
        return f"{size / 2**30:.1f} GiB"
    return f"{size / 2**20:.0f} MiB" if size >= 2**20 else f"{size} bytes"


def check_regular(path, source=None, what: str = "file") -> os.stat_result:
    """The ``os.stat`` of ``path`` (links resolved) once it names a regular file; else an
    :class:`InputError` saying what it is: missing, a broken link (and to what), a link loop,
    a directory, a named pipe, a device, a socket, unreadable for want of permission.

    Parameters
    ----------
    path : str or os.PathLike
    source : str, optional
        The name messages give (default: ``path``).
    what : str
        What the file should be, for the message (``"mesh file"``, ``"skeleton JSON"``).
    """
    path = os.fspath(path)
    source = path if source is None else source
    try:
        status = os.stat(path)
    except FileNotFoundError:
        try:
            if stat.S_ISLNK(os.lstat(path).st_mode):
                raise InputError(f"is a broken link to {quote_name(os.readlink(path))} (which "
                                 "does not exist)", source) from None
        except OSError:
            pass
        raise InputError("no such file", source) from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError("is a link loop (its symbolic links lead back to themselves)",
                             source) from None
        if exc.errno == errno.ENOTDIR:
            raise InputError("no such file (a part of the path is a file, not a folder)",
                             source) from None
        if isinstance(exc, PermissionError):
            raise InputError("cannot be read: permission denied (check the permissions of "
                             "the file and its folders)", source) from None
        raise InputError(f"cannot be read: {(exc.strerror or str(exc)).lower()}",
                         source) from None
    if not stat.S_ISREG(status.st_mode):
        kind = _kind(status.st_mode)
        through = ""
        if os.path.islink(path):
            through = f"leads (through a link) to {quote_name(os.path.realpath(path))}, "
        if stat.S_ISDIR(status.st_mode):
            raise InputError(f"{through or 'is '}{kind}, not a {what}", source)
        raise InputError(f"{through or 'is '}{kind}, not a regular file: forcerig reads "
                         f"{what}s only from regular files", source)
    return status


@contextlib.contextmanager
def open_regular(path, source=None, what: str = "file", limit: int = MAX_FILE_BYTES):
    """A binary file object of ``path`` and its size, once it is a regular file of at most
    ``limit`` bytes: checked by :func:`check_regular` before it is opened, opened without
    blocking (a named pipe put in its place cannot hang the open) and checked again on the
    opened descriptor (``os.fstat``), so that what is read is the file that was checked.

    Yields
    ------
    handle : binary file object
    size : int
        The size the descriptor reports; read no more than this.
    """
    path = os.fspath(path)
    source = path if source is None else source
    check_regular(path, source, what)
    flags = (os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
             | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0))
    try:
        fd = os.open(path, flags)
    except PermissionError:
        raise InputError("cannot be read: permission denied (check the file's permissions)",
                         source) from None
    except OSError as exc:
        check_regular(path, source, what)  # changed since: say what it is now
        raise InputError(f"cannot be read: {(exc.strerror or str(exc)).lower()}",
                         source) from None
    with os.fdopen(fd, "rb", buffering=0) as handle:
        status = os.fstat(fd)
        if not stat.S_ISREG(status.st_mode):
            raise InputError(f"became {_kind(status.st_mode)} while being opened, not a "
                             f"regular file: forcerig reads {what}s only from regular files",
                             source)
        if status.st_size > limit:
            raise InputError(f"is {_size_text(status.st_size)}, more than the "
                             f"{_size_text(limit)} forcerig reads from one {what}", source)
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        yield handle, status.st_size


def read_bytes(path, source=None, *, what: str = "file", limit: int = MAX_FILE_BYTES) -> bytes:
    """The whole of a regular file, or an :class:`InputError` saying why it cannot be read.

    The one way forcerig reads a file it is given (meshes, their glTF buffers and images,
    skeletons, rigs, references, batch inputs): :func:`open_regular`'s checks, then at most the
    size the opened file reports (a file that grows while it is read is read as it was).

    Parameters
    ----------
    path : str or os.PathLike
    source : str, optional
        The name messages give (default: ``path``).
    what : str
        What the file should be (``"mesh file"``), for messages.
    limit : int
        The largest size read (:data:`MAX_FILE_BYTES`); a larger file is refused unread.
    """
    source = os.fspath(path) if source is None else source
    try:
        with open_regular(path, source, what, limit) as (handle, size):
            chunks, left = [], size
            while left > 0:
                block = handle.read(min(left, 1 << 24))
                if not block:
                    break
                chunks.append(block)
                left -= len(block)
            return b"".join(chunks)
    except InputError:
        raise
    except OSError as exc:
        raise InputError(f"cannot be read: {(exc.strerror or str(exc)).lower()}",
                         source) from None


def read_text(path, source=None, *, what: str = "file", limit: int = MAX_FILE_BYTES) -> str:
    """:func:`read_bytes` decoded as UTF-8 (a byte-order mark dropped), or an
    :class:`InputError` naming the byte that is not UTF-8 and its line."""
    source = os.fspath(path) if source is None else source
    data = strip_bom(read_bytes(path, source, what=what, limit=limit))
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"is not UTF-8 text (byte 0x{data[exc.start]:02x} on line "
                         f"{line_of(data, exc.start)}): not a {what}", source) from None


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

_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
_DATA_URI = re.compile(r"^data:([^,]*?)(;base64)?,", re.IGNORECASE | re.DOTALL)


def _shown_uri(uri: str) -> str:
    return repr(uri if len(uri) <= 80 else uri[:60] + "..." + uri[-12:])


def resource_path(uri: str, folder: str, source: str, what: str = "buffer") -> str:
    """The file a glTF (or MTL) ``uri`` names, in ``folder`` or below it.

    A glTF file may name only files in and below its own folder: a ``uri`` with another
    scheme (``http:``, ``file:``), an absolute path, a ``..`` step, or a symbolic link leading
    out of the folder is refused, unread, with the ``uri`` quoted.

    Returns
    -------
    str
        The path to read (it may not exist).
    """

    shown = f"its {what} uri {_shown_uri(uri)}"
    if _SCHEME.match(uri) and not re.match(r"^[A-Za-z]:[/\\]", uri):
        scheme = uri.split(":", 1)[0]
        raise InputError(f"{shown} uses the scheme {scheme + ':'!r}: forcerig reads only files "
                         "in the model's folder and below, by relative path (refused unread)",
                         source)
    name = unquote(uri)
    if "\0" in name or not name.strip():
        raise InputError(f"{shown} is not a file name (refused unread)", source)
    if name.startswith(("/", "\\")) or os.path.isabs(name) or re.match(r"^[A-Za-z]:", name):
        raise InputError(f"{shown} is an absolute path: a glTF file may name only files in its "
                         "own folder and below (refused unread)", source)
    parts = [part for part in re.split(r"[/\\]", name) if part not in ("", ".")]
    if ".." in parts:
        raise InputError(f"{shown} leads out of the model's folder ('..'): a glTF file may name "
                         "only files in its own folder and below (refused unread)", source)
    target = os.path.join(folder, *parts)
    root = os.path.realpath(folder)
    real = os.path.realpath(target)
    if os.path.commonpath([root, real]) != root:
        raise InputError(f"{shown} leads (through a link) out of the model's folder, to "
                         f"{quote_name(real)}: a glTF file may name only files in its own folder "
                         "and below (refused unread)", source)
    return target


def data_uri_bytes(uri: str, source: str, what: str = "buffer", length=None) -> bytes:
    """The bytes of a ``data:`` URI: strict base64 (no stray characters, right padding),
    decoding to exactly ``length`` bytes when given; else an :class:`InputError` saying which."""

    found = _DATA_URI.match(uri)
    if found is None:
        raise InputError(f"its {what} has a malformed data: uri (no ',' after the media type)",
                         source)
    if not found.group(2):
        raise InputError(f"its {what}'s data: uri is not base64 (glTF embeds data as "
                         "'data:...;base64,...')", source)
    payload = uri[found.end():]
    try:
        data = base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise InputError(f"its {what}'s data: uri is not valid base64 ({exc}; {len(payload)} "
                         "characters)", source) from None
    if length is not None and len(data) != length:
        raise InputError(f"its {what} declares {length} bytes but its data: uri holds "
                         f"{len(data)}{' (it is cut short)' if len(data) < length else ''}",
                         source)
    return data


def _entries(document: dict, key: str) -> list:
    value = document.get(key, [])
    if not isinstance(value, list):
        raise InputError(f"its {key!r} is not a list", None)
    return value


def _meshopt_fallback(buffer: dict) -> bool:
    extensions = buffer.get("extensions")
    if not isinstance(extensions, dict):
        return False
    return any(isinstance(extensions.get(name), dict) and bool(extensions[name].get("fallback"))
               for name in ("EXT_meshopt_compression", "KHR_meshopt_compression"))


def gltf_resources(document: dict, folder: str, source: str, blob=None) -> dict:
    """Check every buffer and image a glTF document names, before anything is read: files
    confined to ``folder`` (:func:`resource_path`), buffer files present and regular (their
    images may be missing: a texture is lost, not the mesh), ``data:`` URIs strict
    (:func:`data_uri_bytes`), declared lengths whole numbers.

    Parameters
    ----------
    blob : bytes, optional
        A ``.glb``'s BIN chunk: buffer 0 without a ``uri``.

    Returns
    -------
    dict of int to int
        The bytes each buffer really holds, where known (to check the bufferViews against).
    """
    sizes = {}
    try:
        buffers, images = _entries(document, "buffers"), _entries(document, "images")
    except InputError as exc:
        raise InputError(exc.message, source) from None
    for b, buffer in enumerate(buffers):
        what = f"buffer {b}"
        if not isinstance(buffer, dict):
            raise InputError(f"{what} is not a JSON object", source)
        length = buffer.get("byteLength", 0)
        if isinstance(length, bool) or not isinstance(length, int) or length < 0:
            raise InputError(f"{what} has byteLength {length!r}, not a whole number of bytes",
                             source)
        uri = buffer.get("uri")
        if uri is None:
            if b == 0 and blob is not None:
                sizes[b] = len(blob)
            elif not _meshopt_fallback(buffer):
                sizes[b] = 0  # its data is nowhere
            continue
        if not isinstance(uri, str):
            raise InputError(f"{what} has a uri that is not a string ({uri!r})", source)
        if uri[:5].lower() == "data:":
            sizes[b] = len(data_uri_bytes(uri, source, what, length))
            continue
        target = resource_path(uri, folder, source, what)
        if not os.path.lexists(target):
            raise InputError(f"refers to the buffer file {uri!r}, which is missing (looked "
                             f"for {target!r})", source)
        sizes[b] = check_regular(target, f"{source}: {what} file {quote_name(uri)}",
                                 "buffer file").st_size
    for i, image in enumerate(images):
        uri = image.get("uri") if isinstance(image, dict) else None
        if not isinstance(uri, str):
            continue
        if uri[:5].lower() == "data:":
            data_uri_bytes(uri, source, f"image {i}")
        else:
            resource_path(uri, folder, source, f"image {i}")
    return sizes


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


def check_gltf(data: bytes, path: str, source: str) -> bytes:
    """The glTF JSON as UTF-8 bytes, once it parses, names glTF 2.0 and its files are in its
    folder and exist (:func:`gltf_resources`)."""
    text = decode_text(data, "glTF", source)
    document = parse_gltf_json(text, source, False)
    folder = os.path.dirname(os.path.abspath(path))
    _check_views(document, gltf_resources(document, folder, source), source)
    return text.encode("utf-8")


def check_glb(data: bytes, path: str, source: str) -> bytes:
    """A binary glTF's bytes, once its header, chunk lengths and JSON are consistent
    (:func:`forcerig.io.glb.parse_glb`), its files are in its folder and its buffers hold
    what its accessors read."""

    document, blob = parse_glb(data, source)
    folder = os.path.dirname(os.path.abspath(path))
    _check_views(document, gltf_resources(document, folder, source, blob), source)
    return data


# --------------------------------------------------------------------------------------------

class _Resolver:
    """What trimesh asks for beside a mesh (materials, textures, glTF buffers), read by
    :func:`read_bytes` from the mesh's folder and below only (:func:`resource_path`)."""

    def __init__(self, path: str, source: str):
        self.parent = os.path.dirname(os.path.abspath(path))
        self.source = source
        self.skipped = []

    def get(self, name):
        name = str(name)
        try:
            try:
                target = resource_path(name, self.parent, self.source, "file")
            except InputError:
                # As trimesh does: a file named by another machine's path ('C:\\maps\\a.png')
                # is looked for by its base name beside the mesh.
                base = re.split(r"[/\\]", name)[-1]
                if base in ("", ".", "..") or not os.path.lexists(
                        os.path.join(self.parent, base)):
                    raise
                target = resource_path(base, self.parent, self.source, "file")
            blob = read_bytes(target, f"{self.source}: {quote_name(name)}", what="file")
        except InputError as exc:
            self.skipped.append(f"{quote_name(name)}, which it names: {exc.message}")
            raise FileNotFoundError(name) from None
        if name.lower().endswith(".mtl"):
            try:
                blob = decode_text(blob, "MTL", name).encode("utf-8")
            except InputError:
                blob = b""  # a binary .mtl: read the mesh without its materials
        return blob

    __getitem__ = get

    def namespaced(self, namespace):
        return self

    def keys(self):
        return iter(())

    def write(self, name, data):
        raise OSError("forcerig writes nothing beside its inputs")


class _Captured(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages = []

    def emit(self, record):
        try:
            self.messages.append(record.getMessage())
        except Exception:  # pragma: no cover - a malformed log record
            pass


#: trimesh's warnings while reading that say nothing the user can act on, or that forcerig
#: says better itself (it checks the data first, and refuses what these would guess at).
_NOISE = ("unable to", "failed to load", "specified material", "no vertices found")


@contextlib.contextmanager
def library_log(source: str):
    """Within the block, trimesh's log lines of warning level and above reach no terminal:
    each, once, becomes an :class:`~forcerig.errors.InputWarning` naming ``source``, except
    the noise of :data:`_NOISE`."""


    logger = logging.getLogger("trimesh")
    handler = _Captured()
    propagate = logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        yield handler
    finally:
        logger.removeHandler(handler)
        logger.propagate = propagate
        for message in dict.fromkeys(handler.messages):
            if not message.lower().startswith(_NOISE):
                warnings.warn(f"{quote_name(source)}: {message}", InputWarning, stacklevel=3)


def trimesh_load(data: bytes, file_type: str, path: str, source: str, **kwargs):
    """trimesh's reading of ``data`` (already checked), with files it refers to (materials,
    textures, buffers) read from ``path``'s folder and below (a reference elsewhere is left
    out, with a warning), material text decoded as above, and trimesh's log kept off the
    terminal (:func:`library_log`)."""
    # start-up time: trimesh loads only for the formats forcerig does not read itself
    import trimesh

    resolver = _Resolver(path, source)
    try:
        with library_log(source), warnings.catch_warnings():
            # numpy's RuntimeWarnings from trimesh's own arithmetic (a texture's all-NaN
            # slice, say) are no line for the user: what matters, forcerig checks and says.
            warnings.simplefilter("ignore")
            loaded = trimesh.load(io.BytesIO(data), file_type=file_type, resolver=resolver,
                                  **kwargs)
    except FileNotFoundError as exc:
        if resolver.skipped:
            raise InputError(f"cannot use {resolver.skipped[-1]}",
                             source) from None
        raise InputError(f"refers to a file that is missing ({exc})", source) from None
    except ModuleNotFoundError as exc:

        raise MissingDependencyError(f"reading it needs the Python package {exc.name!r}: "
                                     f"pip install {exc.name}", source) from None
    except InputError:
        raise
    except RecursionError:
        raise InputError("cannot read mesh (it nests too deeply)", source) from None
    except MemoryError:
        raise InputError("cannot read mesh (it would need more memory than this machine "
                         "has)", source) from None
    except Exception as exc:  # trimesh raises many kinds; all mean "cannot read"
        raise InputError(f"cannot read mesh ({type(exc).__name__}: {exc})", source) from None
    for message in dict.fromkeys(resolver.skipped):
        warnings.warn(f"{quote_name(source)}: left out {message}",
                      InputWarning, stacklevel=2)
    return loaded
