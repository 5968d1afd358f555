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
from ..io.formats import decode_text, read_bytes
from .clip import Clip, euler_quats, rotation_part

__all__ = ["read_bvh", "parse_bvh", "bvh_text"]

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
            rotations[:, j] = euler_quats(order, np.stack(angles, axis=1))
    identity = np.zeros((n, 4))
    identity[:, 3] = 1.0
    parents_array = np.array(parents, dtype=np.int64)
    return Clip(name=name, names=tuple(names), parents=np.array(parents, dtype=np.int64),
                rest_translations=offsets, rest_rotations=identity, rest_scales=np.ones((n, 3)),
                rotations=rotations, translations=translations,
                scales=np.ones((frames, n, 3)), fps=_rate(frame_time),
                roles=(None,) * n, plan=None, source=source, up=None,
                grounded=_offsets_stand(offsets, parents_array, translations))


def _offsets_stand(offsets, parents, translations):
    """Whether the ``OFFSET`` pose stands where the motion does: its roots start within a tenth
    of the skeleton's size of their offsets. CMU's roots have a zero offset and start at hip
    height: their rest pose is then put on the motion's floor (:meth:`.clip.Clip.read_roles`)."""
    rest = np.zeros_like(offsets)
    for j, p in enumerate(parents):
        rest[j] = offsets[j] + (rest[p] if p >= 0 else 0.0)
    size = float(np.ptp(rest, axis=0).max()) or 1.0
    roots = parents < 0
    return bool(np.linalg.norm(translations[0, roots] - offsets[roots], axis=1).max() < 0.1 * size)


def _rate(frame_time):
    """Frames per second of a ``Frame Time``: files write ``0.0333333`` for 30 fps and
    ``0.00833333`` for 120; a rate within 0.01% of a whole number is that number."""
    rate = 1.0 / frame_time
    return float(round(rate)) if abs(rate - round(rate)) < 1e-4 * rate else float(rate)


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


def bvh_text(clip, *, order: str = "ZXY", scale: float = 1.0, end_sites: bool = True,
             root_channels: int = 6) -> str:
    """A clip as BVH text, in the form motion-capture files take.

    Every joint's rest orientation becomes the world's (BVH has no rest rotations: offsets
    are world-axis vectors and channels turn away from them); joints other than the roots carry
    three rotation channels in ``order``, and three position channels before them where the
    clip moves them by translation (KayKit's hips); leaf bones become ``End Site`` blocks
    where ``end_sites`` (a reader names them ``<parent>_end``).

    Parameters
    ----------
    clip : Clip
    order : str
        Euler channel order, e.g. ``ZXY`` (CMU's), ``ZYX``, ``XYZ`` (Blender's).
    scale : float
        Length unit: positions and offsets are multiplied by it (39.37 for inches from metres).
    end_sites : bool
    root_channels : {6, 3}
        Channels of a root joint: position and rotation, or rotation only.

    Returns
    -------
    str
    """
    order = order.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise ValueError(f"order must hold X, Y and Z once each, not {order!r}")
    world = clip.world()
    rest, rest_pos = clip.rest_world()
    n_f, n = world.shape[:2]
    parents = np.asarray(clip.parents)
    turn = rotation_part(world) @ np.swapaxes(rotation_part(rest), -1, -2)[None]
    children = [[] for _ in range(n)]
    for j in range(n):
        if parents[j] >= 0:
            children[parents[j]].append(j)
    end = [end_sites and parents[j] >= 0 and not children[j] for j in range(n)]
    # Local translation of each joint in its parent's BVH frame, frame by frame.
    moved = world[:, :, :3, 3].copy()
    inner = parents >= 0
    moved[:, inner] = np.einsum("fjba,fjb->fja", turn[:, parents[inner]],
                                moved[:, inner] - world[..., :3, 3][:, parents[inner]])
    rest_offset = rest_pos - np.where(inner[:, None], rest_pos[np.maximum(parents, 0)], 0.0)
    size = float(np.ptp(rest_pos, axis=0).max()) or 1.0
    slides = np.abs(moved - rest_offset[None]).max(axis=(0, 2)) > 1e-6 * size
    lines, columns = ["HIERARCHY"], []
    axis_name = {"X": "Xrotation", "Y": "Yrotation", "Z": "Zrotation"}

    def write(j, depth):
        pad = "  " * depth
        # a root's offset is where the rest pose stands (position channels then replace it)
        offset = (rest_pos[j] - (rest_pos[parents[j]] if parents[j] >= 0 else 0.0)) * scale
        numbers = " ".join(f"{v:.6f}" for v in offset)
        if end[j]:
            lines.extend([f"{pad}End Site", f"{pad}{{", f"{pad}  OFFSET {numbers}", f"{pad}}}"])
            return
        head = "ROOT" if parents[j] < 0 else "JOINT"
        lines.extend([f"{pad}{head} {clip.names[j]}", f"{pad}{{", f"{pad}  OFFSET {numbers}"])
        chans = [axis_name[a] for a in order]
        if (parents[j] < 0 and root_channels == 6) or (parents[j] >= 0 and slides[j]):
            chans = ["Xposition", "Yposition", "Zposition"] + chans
        lines.append(f"{pad}  CHANNELS {len(chans)} {' '.join(chans)}")
        columns.append(j)
        for k in children[j]:
            write(k, depth + 1)
        lines.append(f"{pad}}}")

    for j in range(n):
        if parents[j] < 0:
            write(j, 0)
    local = turn.copy()
    local[:, inner] = np.swapaxes(turn[:, parents[inner]], -1, -2) @ turn[:, inner]
    blocks = []
    for j in columns:
        angles = Rotation.from_matrix(local[:, j]).as_euler(order, degrees=True)
        if (parents[j] < 0 and root_channels == 6) or (parents[j] >= 0 and slides[j]):
            blocks.append(moved[:, j] * scale)
        blocks.append(angles)
    values = np.concatenate(blocks, axis=1) if blocks else np.zeros((n_f, 0))
    lines.extend(["MOTION", f"Frames: {n_f}", f"Frame Time: {1.0 / clip.fps:.8f}"])
    lines.extend(" ".join(f"{v:.6f}" for v in row) for row in values)
    return "\n".join(lines) + "\n"
