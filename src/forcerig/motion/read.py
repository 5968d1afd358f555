"""Reading a clip from whatever the user names: a BVH file, a glTF/GLB file with animations,
an FBX file (through Blender: converted to glTF by a converter the caller passes in, since
Blender is found by :mod:`forcerig.export.fbx`, a later stage), or a shipped clip's name.
Every clip comes back with roles read from its bone names (:meth:`.clip.Clip.read_roles`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile

from ..body.roles import humanoid_structure, quadruped_structure, winged_structure
from ..core.errors import InputError
from .bvh import read_bvh
from .clip import Clip
from .gltf_clip import load_gltf, gltf_animation_names, read_gltf_clip
from .library import library_clip, library_entries

__all__ = ["read_clip", "read_clips", "check_clips", "read_bone_map", "list_library", "CLIP_SUFFIXES", "KNOWN_ROLES"]

#: File suffixes :func:`read_clip` reads.
CLIP_SUFFIXES = (".bvh", ".glb", ".gltf", ".fbx")

#: Every role a bone map may name (the humanoid's with fingers, the quadruped's, the winged
#: body's, with long chains).
KNOWN_ROLES = frozenset(
    r for structure in (humanoid_structure(fingers=True),
                        quadruped_structure(n_spine=8, n_neck=6, n_tail=12, jaw=True, ears=True),
                        winged_structure(n_spine=8, n_neck=6, n_tail=12))
    for r, _ in structure)


def read_clip(spec, *, plan=None, animation=None, bone_map=None, fbx_to_gltf=None,
              library=None) -> Clip:
    """One clip, with roles.

    Parameters
    ----------
    spec : str or os.PathLike
        A ``.bvh``, ``.glb``, ``.gltf`` or ``.fbx`` file, or a shipped clip's name (``walk``;
        ``forcerig clips`` lists them). ``FILE.glb#NAME`` picks the animation ``NAME``.
    plan : str, optional
        The body plan wanted: picks the shipped clip of that plan (``walk`` exists for
        humanoids and quadrupeds); files read their own plan from their bones.
    animation : str or int, optional
        For glTF and FBX files: the animation (default the first).
    bone_map : dict, optional
        ``{clip bone: role}`` overriding what the names read (see :func:`read_bone_map`).
    fbx_to_gltf : callable, optional
        ``fbx_to_gltf(fbx_path, folder) -> glb_path``: how FBX files are read (Blender); without
        one an FBX clip is refused.
    library : str, optional
        The shipped clips' folder (default the package's).

    Raises
    ------
    InputError
        No such file or clip, a suffix forcerig does not read, or a file that cannot be read
        (the message says what is wrong in it).
    """
    text = os.fspath(spec)
    if animation is None and "#" in text and not os.path.exists(text):
        text, animation = text.rsplit("#", 1)
    suffix = os.path.splitext(text)[1].lower()
    if not os.path.exists(text):
        if suffix in CLIP_SUFFIXES or os.sep in text or "/" in text:
            raise InputError("no such clip file", text)
        clip = library_clip(text, plan=plan, folder=library)
        return clip.read_roles(plan=clip.plan, bone_map=bone_map) if bone_map else clip
    if os.path.isdir(text):
        raise InputError("is a folder, not a clip file", text)
    if suffix == ".bvh":
        clip = read_bvh(text)
    elif suffix in (".glb", ".gltf"):
        clip = read_gltf_clip(text, animation)
    elif suffix == ".fbx":
        clip = _read_fbx(text, animation, fbx_to_gltf)
    else:
        raise InputError(f"is not a clip forcerig reads (suffix {suffix or 'none'}; it reads "
                         f"{', '.join(CLIP_SUFFIXES)} or a shipped clip's name)", text)
    return clip.read_roles(bone_map=bone_map)


def _read_fbx(path, animation, fbx_to_gltf):
    if fbx_to_gltf is None:
        raise InputError("is an FBX clip: reading FBX needs Blender (install it, or convert "
                         "the clip to glTF or BVH)", path)
    with tempfile.TemporaryDirectory(prefix="forcerig-clip-") as work:
        converted = fbx_to_gltf(path, work)
        clip = read_gltf_clip(converted, animation)
    stem = os.path.splitext(os.path.basename(path))[0]
    # Blender names an FBX take's action "Armature|Take": the take's name is the last part
    name = clip.name.split("|")[-1] if clip.name and not clip.name.startswith("animation_") \
        else stem
    return dataclasses.replace(clip, source=path, name=name)


def read_clips(specs, **kwargs) -> list[Clip]:
    """:func:`read_clip` of each; a glTF file named without ``#NAME`` gives all its
    animations."""
    out = []
    for spec in specs:
        text = os.fspath(spec)
        suffix = os.path.splitext(text)[1].lower()
        if suffix in (".glb", ".gltf") and os.path.isfile(text) and kwargs.get("animation") is None:
            document, _, _ = load_gltf(text)
            names = gltf_animation_names(document)
            if len(names) > 1:
                out.extend(read_clip(text, animation=k, **kwargs) for k in range(len(names)))
                continue
        out.append(read_clip(text, **kwargs))
    return out


def check_clips(specs, *, library=None) -> None:
    """Refuse, before any work, what :func:`read_clip` would refuse of ``specs``: missing or
    unreadable files (FBX files are only checked to exist: reading them needs Blender) and
    names no shipped clip has.

    Raises
    ------
    InputError
    """
    names = {e.name for e in library_entries(library)}
    for spec in specs:
        text = os.fspath(spec)
        path = text.rsplit("#", 1)[0] if "#" in text and not os.path.exists(text) else text
        if os.path.exists(path):
            if os.path.splitext(path)[1].lower() != ".fbx":
                read_clip(text, library=library)
        elif text not in names:
            read_clip(text, library=library)   # raises, saying what is wrong


def read_bone_map(path, clip_names=None, rig_names=None, rig_roles=None, *,
                  values: bool = True) -> dict:
    """A bone map file: a JSON object ``{clip bone: role or rig bone}``.

    Values that are roles (``thigh.L``, ``hips``) give the clip bone that role; values that are
    rig bone names give it the role of that rig bone. With ``values`` False only the file is
    checked (JSON, an object of strings) and returned as it is.

    Returns
    -------
    dict
        ``{clip bone: role}``.

    Raises
    ------
    InputError
        Not JSON, not an object of strings, or a value that is neither a role nor a rig bone
        with a role.
    """
    source = os.fspath(path)
    try:
        with open(source, encoding="utf-8") as handle:
            data = json.load(handle)
    except FileNotFoundError:
        raise InputError("no such bone map file", source) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the bone map ({exc})", source) from None
    except ValueError as exc:
        raise InputError(f"the bone map is not JSON ({exc})", source) from None
    if not isinstance(data, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                             for k, v in data.items()):
        raise InputError("the bone map must be a JSON object of clip bone names to roles or "
                         "rig bone names", source)
    if not values:  # the file only (before the rig exists): its values are checked later
        return dict(data)
    rig_role = {}
    if rig_names is not None and rig_roles is not None:
        rig_role = {n: r for n, r in zip(rig_names, rig_roles) if r}
    out = {}
    for bone, value in data.items():
        if value in KNOWN_ROLES:
            out[bone] = value
        elif value in rig_role:
            out[bone] = rig_role[value]
        else:
            raise InputError(f"the bone map gives {bone!r} {value!r}, which is neither a role "
                             "(thigh.L, hips ...) nor a rig bone with a role", source)
    if len(set(out.values())) != len(out):
        raise InputError("the bone map gives the same role to two bones", source)
    return out


def list_library(folder=None) -> list[dict]:
    """The shipped clips for ``forcerig clips``: name, plan, frames, fps, seconds, loop,
    licence and source of each."""
    out = []
    for entry in library_entries(folder):
        clip = read_gltf_clip(entry.file, entry.animation)
        out.append({"name": entry.name, "plan": entry.plan, "frames": clip.n_frames,
                    "fps": clip.fps, "seconds": clip.duration, "loop": entry.loop,
                    "licence": entry.licence, "source": entry.source})
    return out

