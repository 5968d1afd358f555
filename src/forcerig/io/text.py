"""Text and JSON of the files forcerig reads: text-format mesh files decoded (UTF-8, else
Latin-1; binary data and UTF-16 refused with the line), and a glTF document parsed, for
:mod:`forcerig.io.formats` and the GLB container (:mod:`forcerig.io.glb`) alike."""

from __future__ import annotations

import json

from ..core.errors import InputError

#: Bytes a text mesh file may hold: tab, line feed, vertical tab, form feed, carriage return,
#: and everything from the space up (UTF-8 and Latin-1 text). Anything else is binary data.
_TEXT_BYTES = bytes([9, 10, 11, 12, 13]) + bytes(range(32, 256))


def line_of(data: bytes, offset: int) -> int:
    """The 1-based line of byte ``offset`` in ``data``."""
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
        raise InputError(f"has {what} on line {line_of(data, at)}: binary data, not a text "
                         f"{kind} file", source)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        # Every byte is a Latin-1 character; mesh syntax is ASCII, so only comments and names
        # (object, group, material names) can hold the others.
        return data.decode("latin-1")


def strip_bom(data: bytes) -> bytes:
    return data[3:] if data.startswith(b"\xef\xbb\xbf") else data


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
