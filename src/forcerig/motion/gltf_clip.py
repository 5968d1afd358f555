"""Reading an animation of a glTF 2.0 file (``.glb``, or ``.gltf`` with its buffers) into a
:class:`~.clip.Clip`, on whatever skeleton the file holds.

The clip's bones are the skin's joints and their ancestors. The reference pose is the bind
pose given by the skin's inverse bind matrices (a file's node rest pose need not be it: the
Quaternius files' is not); nodes outside the skin keep their node transform. Channels are
sampled at the file's own key rate (the median key spacing of the longest sampler):
``LINEAR`` translations and scales interpolate linearly and rotations by spherical
interpolation (scipy's ``Slerp``), ``STEP`` holds the last key, ``CUBICSPLINE`` uses its key
values (the tangents are dropped). Bones or paths no channel drives keep the node's transform.
"""

from __future__ import annotations

import base64
import json
import os

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from urllib.parse import unquote

from ..core.errors import InputError
from ..io.formats import decode_text, parse_gltf_json, read_bytes
from ..io.glb import node_matrix, parse_glb, read_accessor, unique_names
from .clip import Clip

__all__ = ["read_gltf_clip", "gltf_animation_names", "load_gltf"]


def load_gltf(path) -> tuple[dict, bytes, str]:
    """The JSON document and first buffer of a ``.glb`` or ``.gltf`` file, and its name."""
    source = os.fspath(path)
    data = read_bytes(source, source)
    if data[:4] == b"glTF":
        document, blob = parse_glb(data, source)
        return document, blob, source
    document = parse_gltf_json(decode_text(data, "glTF", source), source, False)
    buffers = document.get("buffers") or []
    blob = b""
    if buffers:
        uri = buffers[0].get("uri")
        if uri is None:
            raise InputError("its first buffer has no uri", source)
        if uri.startswith("data:"):
            try:
                blob = base64.b64decode(uri.split(",", 1)[1])
            except (ValueError, IndexError):
                raise InputError("its buffer's data URI is not base64", source) from None
        else:
            name = os.path.join(os.path.dirname(source), unquote(uri))
            blob = read_bytes(name, name)
    return document, blob, source


def gltf_animation_names(document: dict) -> list[str]:
    """The names of a document's animations (``animation_K`` for unnamed ones)."""
    return [a.get("name") or f"animation_{k}" for k, a in enumerate(document.get("animations") or [])]


def read_gltf_clip(path, animation: str | int | None = None):
    """Read one animation of a glTF file.

    Parameters
    ----------
    path : str or os.PathLike
    animation : str or int, optional
        The animation's name or index; default the first.

    Returns
    -------
    Clip
        Roles unknown (None), ``plan`` None, ``up`` +Y (glTF's).

    Raises
    ------
    InputError
        Not glTF, no animation (or none of that name), no skin and no animated node, or a
        malformed accessor.
    """
    document, blob, source = load_gltf(path)
    try:
        return _clip(document, blob, source, animation)
    except InputError:
        raise
    except (ValueError, IndexError, KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"malformed glTF animation ({type(exc).__name__}: {exc})",
                         source) from None


def _clip(document, blob, source, animation):
    animations = document.get("animations") or []
    if not animations:
        raise InputError("holds no animation (a clip file needs one)", source)
    names = gltf_animation_names(document)
    if animation is None:
        index = 0
    elif isinstance(animation, int):
        index = animation
    elif animation in names:
        index = names.index(animation)
    else:
        raise InputError(f"has no animation named {animation!r} (it has {', '.join(names)})",
                         source)
    anim = animations[index]
    nodes = document.get("nodes") or []
    parent_of = {}
    for k, node in enumerate(nodes):
        for child in node.get("children") or []:
            parent_of[child] = k

    skins = document.get("skins") or []
    channels = anim.get("channels") or []
    animated = {c["target"]["node"] for c in channels if c.get("target", {}).get("node") is not None}
    # The skin most of the animated nodes belong to.
    skin = max(skins, key=lambda s: len(animated & set(s.get("joints") or [])), default=None)
    joints = list(skin.get("joints") or []) if skin else []
    keep = set(joints) | animated
    for k in list(keep):
        while k in parent_of:
            k = parent_of[k]
            keep.add(k)
    if not keep:
        raise InputError(f"animation {names[index]!r} drives no node", source)
    # Parents-first order: depth-first from the roots, children in file order.
    order = []
    roots = sorted(k for k in keep if k not in parent_of)
    stack = roots[::-1]
    while stack:
        k = stack.pop()
        order.append(k)
        stack.extend([c for c in (nodes[k].get("children") or []) if c in keep][::-1])
    slot = {k: i for i, k in enumerate(order)}
    n = len(order)
    parents = np.array([slot.get(parent_of.get(k), -1) for k in order], dtype=np.int64)

    # Node transforms (the defaults of every frame) and the reference pose.
    node_local = np.stack([node_matrix(nodes[k]) for k in order])
    node_t, node_r, node_s = decompose(node_local)
    world_ref = np.empty((n, 4, 4))
    bind = {}
    if skin is not None and skin.get("inverseBindMatrices") is not None:
        ibm = read_accessor(document, blob, skin["inverseBindMatrices"]).reshape(-1, 4, 4)
        for k, node_index in enumerate(joints):
            bind[node_index] = np.linalg.inv(ibm[k].T)
    for i, k in enumerate(order):
        parent = parents[i]
        world_ref[i] = bind.get(k, (world_ref[parent] if parent >= 0 else np.eye(4)) @ node_local[i])
    local_ref = world_ref.copy()
    for i in range(n):
        if parents[i] >= 0:
            local_ref[i] = np.linalg.inv(world_ref[parents[i]]) @ world_ref[i]
    rest_t, rest_r, rest_s = decompose(local_ref)

    # Sampling times.
    samplers = anim.get("samplers") or []
    inputs = {}
    for sampler in samplers:
        if sampler["input"] not in inputs:
            inputs[sampler["input"]] = read_accessor(document, blob, sampler["input"]).astype(np.float64)
    longest = max(inputs.values(), key=len)
    start = min(float(t.min()) for t in inputs.values() if len(t))
    end = max(float(t.max()) for t in inputs.values() if len(t))
    steps = np.diff(longest)
    steps = steps[steps > 1e-9]
    fps = 1.0 / float(np.median(steps)) if len(steps) else 30.0
    if abs(fps - round(fps)) < 1e-3 * fps:
        fps = float(round(fps))
    n_frames = int(round((end - start) * fps)) + 1
    times = start + np.arange(n_frames) / fps
    times[-1] = min(times[-1], end)

    translations = np.repeat(node_t[None], n_frames, axis=0)
    rotations = np.repeat(node_r[None], n_frames, axis=0)
    scales = np.repeat(node_s[None], n_frames, axis=0)
    for channel in channels:
        target = channel.get("target") or {}
        node_index, path = target.get("node"), target.get("path")
        if node_index not in slot or path not in ("translation", "rotation", "scale"):
            continue  # morph weights and channels of other nodes
        sampler = samplers[channel["sampler"]]
        key_times = inputs[sampler["input"]]
        values = read_accessor(document, blob, sampler["output"])
        interpolation = sampler.get("interpolation", "LINEAR")
        width = 4 if path == "rotation" else 3
        values = values.reshape(-1, width)
        if interpolation == "CUBICSPLINE":
            values = values.reshape(-1, 3, width)[:, 1]
        if len(values) != len(key_times):
            raise InputError(f"animation {names[index]!r}: a sampler has {len(key_times)} key "
                             f"times and {len(values)} values", source)
        sampled = _sample(key_times, values, times, interpolation, path == "rotation")
        out = {"translation": translations, "rotation": rotations, "scale": scales}[path]
        out[:, slot[node_index]] = sampled

    node_names = [nodes[k].get("name") or f"node_{k}" for k in order]
    return Clip(name=names[index], names=_unique(node_names), parents=parents,
                rest_translations=rest_t, rest_rotations=rest_r, rest_scales=rest_s,
                rotations=rotations, translations=translations, scales=scales, fps=fps,
                roles=(None,) * n, plan=None, source=source, up=np.array([0.0, 1.0, 0.0]))


def _unique(names):
    return tuple(unique_names(names, len(names)))


def decompose(matrices: np.ndarray):
    """``(n, 3)`` translations, ``(n, 4)`` ``xyzw`` rotations and ``(n, 3)`` scales of
    ``(n, 4, 4)`` affine matrices without shear (a mirrored one keeps its mirror in ``x``)."""
    linear = matrices[:, :3, :3]
    scales = np.linalg.norm(linear, axis=1)
    flip = np.linalg.det(linear) < 0
    scales[flip, 0] *= -1.0
    rot = linear / scales[:, None, :]
    rotations = Rotation.from_matrix(rot).as_quat()
    return matrices[:, :3, 3].copy(), rotations, scales


def _sample(key_times, values, times, interpolation, rotation):
    """Values of one sampler at ``times`` (clamped to its keys)."""
    if len(key_times) == 1:
        return np.repeat(values[:1], len(times), axis=0)
    if interpolation == "STEP":
        k = np.clip(np.searchsorted(key_times, times + 1e-9, side="right") - 1, 0, len(values) - 1)
        return values[k]
    clamped = np.clip(times, key_times[0], key_times[-1])
    if rotation:
        keys = Rotation.from_quat(values)
        # Slerp wants strictly increasing times: drop repeated keys.
        keep = np.concatenate([[True], np.diff(key_times) > 0])
        return Slerp(key_times[keep], keys[keep])(clamped).as_quat()
    return np.stack([np.interp(clamped, key_times, values[:, c]) for c in range(values.shape[1])],
                    axis=1)
