"""Animating a rig: clips (BVH, glTF, FBX, shipped) retargeted onto a rig and written as named
animations of a ``.glb`` (or an ``.fbx`` through Blender).

:func:`animate` is what ``forcerig animate`` and ``forcerig rig --animate`` call; the maths is
:func:`forcerig.motion.retarget.retarget`, on a rig read from the file
(:func:`forcerig.export.gltf.animation.target_from_document`) or held in memory.
"""

from __future__ import annotations

import os
import tempfile

from ..core.errors import OptionError
from ..io.atomic import atomic_write
from ..io.glb import pack_glb, parse_glb
from ..motion.clip import Clip
from ..motion.gltf_clip import load_gltf
from ..motion.read import read_bone_map, read_clips
from .fbx import fbx_to_gltf, find_blender, glb_to_fbx
from .gltf.animation import animate_document, target_from_document
from .gltf.writer import glb_bytes

__all__ = ["animate", "animated_glb"]

#: What ``animate`` writes, by suffix.
OUTPUT_SUFFIXES = (".glb", ".fbx")


def animated_glb(rig, clips, *, bone_map=None, feet: bool = True, keep_animations: bool = True):
    """The ``.glb`` bytes of a rig with the clips as animations, and the motions.

    Parameters
    ----------
    rig : Rig or str or os.PathLike
        A rig in memory (:func:`forcerig.rig`), or a skinned ``.glb``/``.gltf`` file (ours or an
        artist's) whose joints carry roles or conventional names.
    clips : sequence of (Clip or str)
        Clips, or what :func:`forcerig.motion.read.read_clip` reads (files, shipped names).
    bone_map : str or dict, optional
        A bone map file (JSON ``{clip bone: role or rig bone}``), or such a dict.
    feet : bool
        Plant the feet (see :func:`forcerig.motion.retarget.retarget`).
    keep_animations : bool
        For a file: keep the animations it already holds (else only the clips').

    Returns
    -------
    data : bytes
    motions : list of Motion

    Raises
    ------
    InputError
        A clip or the rig cannot be read, the rig has no roles, or a clip is for another body
        plan (the message names both).
    """
    if isinstance(rig, (str, os.PathLike)):
        document, blob, source = load_gltf(rig)
        if not keep_animations:
            document = {**document, "animations": []}
        roles = plan = up = front = None
    else:
        source = os.path.basename(str(getattr(rig.model, "source", ""))) or "rig"
        body = getattr(rig, "body", None)
        roles = getattr(rig.skeleton, "roles", None)
        plan, up, front = (getattr(body, k, None) for k in ("plan", "up", "front"))
        document, blob = parse_glb(glb_bytes(rig, animation=False), source)
    target, _ = target_from_document(document, blob, source, roles=roles, plan=plan, up=up,
                                     front=front)
    mapping = bone_map
    if isinstance(bone_map, (str, os.PathLike)):
        mapping = read_bone_map(bone_map, rig_names=target.names, rig_roles=target.roles)
    read = [c for c in clips if isinstance(c, Clip)]
    specs = [c for c in clips if not isinstance(c, Clip)]
    if specs:
        fbx = fbx_to_gltf if any(str(s).lower().endswith(".fbx") for s in specs) else None
        read = read + read_clips(specs, plan=target.plan, bone_map=mapping, fbx_to_gltf=fbx)
    if not read:
        raise OptionError("no clip given: name a BVH, glTF or FBX file or a shipped clip")
    document, blob, motions = animate_document(document, blob, source, read, roles=target.roles,
                                               plan=target.plan, up=target.up,
                                               front=target.front, feet=feet)
    return pack_glb(document, blob), motions


def animate(rig, clips, output=None, *, bone_map=None, feet: bool = True,
            keep_animations: bool = True):
    """Retarget clips onto a rig; write the animated rig where ``output`` says.

    ``forcerig.animate(rig, ["walk", "mocap.bvh"], "hero.glb")``. See :func:`animated_glb`
    for the parameters; ``output`` is a ``.glb``, or an ``.fbx`` written through Blender (one
    baked action per clip), or None (nothing written).

    Returns
    -------
    list of Motion
        One per clip: per-frame world rotations and positions of the rig's joints.
    """
    if output is not None:
        suffix = os.path.splitext(os.fspath(output))[1].lower()
        if suffix not in OUTPUT_SUFFIXES:
            raise OptionError(f"cannot write {os.fspath(output)!r}: an animated rig is written "
                              f"as {' or '.join(OUTPUT_SUFFIXES)}")
        if suffix == ".fbx":
            blender = find_blender()
    data, motions = animated_glb(rig, clips, bone_map=bone_map, feet=feet,
                                 keep_animations=keep_animations)
    if output is None:
        return motions
    if suffix == ".glb":
        atomic_write(output, [data])
    else:
        with tempfile.TemporaryDirectory(prefix="forcerig-animate-") as work:
            source = os.path.join(work, "rig.glb")
            with open(source, "wb") as handle:
                handle.write(data)
            glb_to_fbx(source, output, blender=blender)
    return motions
