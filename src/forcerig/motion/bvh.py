"""Reading Biovision Hierarchy (``.bvh``) motion files into a :class:`~.clip.Clip`.

Files are read as they come from motion capture: any frame rate, any unit (inches,
centimetres, metres: retargeting works on ratios), any Euler channel order per joint (CMU's
``Zrotation Yrotation Xrotation``, Blender's ``Xrotation Yrotation Zrotation``), 3- or
6-channel joints, ``End Site`` blocks (kept as bones named ``<joint>_end``, with no channels,
so leaf bones have a direction), several roots. Position channels give the joint's local
translation in place of its ``OFFSET`` (the convention of CMU's and Blender's files).

The parser is this module's own: ``bvhio`` (PyPI) reads the same files to the same rotations
but builds a Python object per joint and frame; ``benchmarks/bench_bvh.py`` compares the two
(figures in ``benchmarks/RESULTS.md``).
"""

from __future__ import annotations

import os

import numpy as np
from scipy.spatial.transform import Rotation

from ..core.errors import InputError

__all__ = ["read_bvh", "parse_bvh"]

_ROTATION = {"xrotation": "X", "yrotation": "Y", "zrotation": "Z"}
_POSITION = {"xposition": 0, "yposition": 1, "zposition": 2}


def read_bvh(path) -> "Clip":
    """Read a BVH file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Clip
        ``name`` is the file's stem; roles are unknown (None) and ``plan`` None.

    Raises
    ------
    InputError
        Missing, unreadable or malformed (the message names the line and what was expected).
    """
    from ..io.formats import decode_text, read_bytes

    source = os.fspath(path)
    text = decode_text(read_bytes(source, source), "BVH", source)
    name = os.path.splitext(os.path.basename(source))[0]
    return parse_bvh(text, source, name=name)


class _Tokens:
    """Whitespace-separated words of the hierarchy, with their line numbers."""

    def __init__(self, lines, source):
        self.words = []
        for number, line in lines:
            for word in line.split():
                self.words.append((word, number))
        self.at = 0
        self.source = source

    def peek(self):
        return self.words[self.at][0] if self.at < len(self.words) else None

    def line(self):
        return self.words[min(self.at, len(self.words) - 1)][1] if self.words else 1

    def take(self, what="a word"):
        if self.at >= len(self.words):
            raise InputError(f"BVH hierarchy ends early (line {self.line()}): expected {what}",
                             self.source)
        word = self.words[self.at][0]
        self.at += 1
        return word

    def expect(self, word):
        line = self.line()
        got = self.take(repr(word))
        if got.upper() != word.upper():
            raise InputError(f"BVH line {line}: expected {word!r}, found {got!r}", self.source)

    def number(self, what):
        line = self.line()
        got = self.take(what)
        try:
            value = float(got)
        except ValueError:
            raise InputError(f"BVH line {line}: expected a number for {what}, found {got!r}",
                             self.source) from None
        if not np.isfinite(value):
            raise InputError(f"BVH line {line}: {what} is {got}", self.source)
        return value


def parse_bvh(text: str, source: str, *, name: str = "clip"):
    """Parse the text of a BVH file (see :func:`read_bvh`)."""
    from .clip import Clip

    lines = text.splitlines()
    motion_line = next((k for k, line in enumerate(lines) if line.strip().upper() == "MOTION"),
                       None)
    if not lines or not lines[0].strip().upper().startswith("HIERARCHY"):
        first = lines[0].strip()[:40] if lines else ""
        raise InputError(f"is not a BVH file (it does not start with HIERARCHY but {first!r})",
                         source)
    if motion_line is None:
        raise InputError("BVH has no MOTION section", source)
    tokens = _Tokens(((k + 1, lines[k]) for k in range(1, motion_line)), source)

    names, parents, offsets, channels = [], [], [], []

    def joint(parent, end=False):
        index = len(names)
        if end:
            # ``End Site``: the name is the parent's, plus ``_end``
            label = f"{names[parent]}_end"
        else:
            label = tokens.take("a joint name")
        names.append(label)
        parents.append(parent)
        tokens.expect("{")
        tokens.expect("OFFSET")
        offsets.append([tokens.number(f"{label}'s OFFSET") for _ in range(3)])
        chans = []
        if not end and (tokens.peek() or "").upper() == "CHANNELS":
            tokens.take()
            line = tokens.line()
            count = tokens.number(f"{label}'s channel count")
            if count != int(count) or not 0 <= count <= 6:
                raise InputError(f"BVH line {line}: {label} declares {count:g} channels "
                                 "(0 to 6 allowed)", source)
            for _ in range(int(count)):
                line = tokens.line()
                word = tokens.take("a channel name")
                key = word.lower()
                if key not in _ROTATION and key not in _POSITION:
                    raise InputError(f"BVH line {line}: unknown channel {word!r} of {label}",
                                     source)
                chans.append(key)
        channels.append(chans)
        while True:
            word = tokens.peek()
            if word is None:
                tokens.take("'}'")
            upper = word.upper()
            if upper == "}":
                tokens.take()
                return index
            if upper == "JOINT":
                tokens.take()
                joint(index)
            elif upper == "END":
                tokens.take()
                tokens.expect("Site")
                joint(index, end=True)
            else:
                raise InputError(f"BVH line {tokens.line()}: expected JOINT, End Site or '}}' "
                                 f"in {label}, found {word!r}", source)

    while tokens.peek() is not None:
        tokens.expect("ROOT")
        joint(-1)
    if not names:
        raise InputError("BVH hierarchy has no ROOT joint", source)

    # MOTION: "Frames: n", "Frame Time: dt", then n rows of numbers.
    header = [lines[k].strip() for k in range(motion_line + 1, min(motion_line + 3, len(lines)))]
    frames = _header_value(header, 0, "Frames:", source, motion_line + 2)
    frame_time = _header_value(header, 1, "Frame Time:", source, motion_line + 3)
    if frames != int(frames) or frames < 1:
        raise InputError(f"BVH line {motion_line + 2}: Frames is {frames:g}; a clip needs at "
                         "least one frame", source)
    if not frame_time > 0:
        raise InputError(f"BVH line {motion_line + 3}: Frame Time is {frame_time:g}; it must be "
                         "positive", source)
    frames = int(frames)
    n_channels = sum(len(c) for c in channels)
    body = "\n".join(lines[motion_line + 3:])
    try:
        values = np.array(body.split(), dtype=np.float64)
    except ValueError:
        bad = next(w for w in body.split() if not _is_number(w))
        raise InputError(f"BVH MOTION holds a word that is not a number: {bad[:20]!r}",
                         source) from None
    if values.size < frames * n_channels:
        rows = values.size / max(n_channels, 1)
        raise InputError(f"BVH MOTION declares {frames} frames of {n_channels} channels but "
                         f"holds {rows:.4g} frames' worth of numbers", source)
    if not np.isfinite(values).all():
        raise InputError("BVH MOTION holds a value that is not finite", source)
    values = values[: frames * n_channels].reshape(frames, n_channels)

    n = len(names)
    offsets = np.array(offsets, dtype=np.float64)
    translations = np.repeat(offsets[None], frames, axis=0)
    rotations = np.zeros((frames, n, 4))
    rotations[..., 3] = 1.0
    column = 0
    for j, chans in enumerate(channels):
        order, angles = "", []
        for key in chans:
            if key in _POSITION:
                translations[:, j, _POSITION[key]] = values[:, column]
            else:
                order += _ROTATION[key]
                angles.append(values[:, column])
            column += 1
        if order:
            if len(set(order)) != len(order):
                raise InputError(f"BVH joint {names[j]} repeats a rotation axis ({order})",
                                 source)
            # Channels apply left to right about the joint's moving axes: intrinsic Euler angles.
            rotations[:, j] = Rotation.from_euler(order, np.stack(angles, axis=1),
                                                  degrees=True).as_quat()
    identity = np.zeros((n, 4))
    identity[:, 3] = 1.0
    return Clip(name=name, names=tuple(names), parents=np.array(parents, dtype=np.int64),
                rest_translations=offsets, rest_rotations=identity, rest_scales=np.ones((n, 3)),
                rotations=rotations, translations=translations,
                scales=np.ones((frames, n, 3)), fps=float(1.0 / frame_time),
                roles=(None,) * n, plan=None, source=source, up=None)


def _is_number(word):
    try:
        float(word)
        return True
    except ValueError:
        return False


def _header_value(header, k, label, source, line):
    if len(header) <= k or not header[k].lower().startswith(label.lower()):
        found = header[k][:30] if len(header) > k else "the end of the file"
        raise InputError(f"BVH line {line}: expected {label!r}, found {found!r}", source)
    text = header[k][len(label):].strip()
    try:
        return float(text)
    except ValueError:
        raise InputError(f"BVH line {line}: {label} {text!r} is not a number", source) from None
