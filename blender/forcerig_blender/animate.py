# SPDX-License-Identifier: GPL-3.0-or-later
"""forcerig's clips in Blender: a clip retargeted onto the active armature, as an action.

``bpy.ops.forcerig.animate(clip="walk")`` (Object > Animation > "Animate with forcerig", and
the sidebar's forcerig tab) reads the clip as ``forcerig animate`` does (a shipped clip's name,
or a BVH, glTF/GLB or FBX file), retargets it with :func:`forcerig.motion.retarget.retarget`
onto the armature's bones, and writes the motion as a new action named after the clip,
assigned to the armature: per frame, each bone's ``rotation_quaternion`` (and the
``location`` of the bones that are not connected to their parent and move), the scene's frame
range and frame rate set to the clip's.

The bones' roles are those ``forcerig.rig`` stored on the armature (each bone's
``forcerig_role``, the armature's ``forcerig_body_plan``, ``forcerig_body_up`` and
``forcerig_body_front``); on any other armature they are read from the bone names
(:func:`forcerig.body.names.roles_of`: Mixamo, Unity, VRM, Unreal, Blender names...).

Keys come from armature-space matrices: the motion gives each joint's posed matrix
``P = [D @ R_rest | p]`` (``D`` its turn from rest, ``p`` its place); a bone's basis (its
keyed transform, Blender's ``matrix_basis``) is ``rest^-1 @ P`` for a root and
``rest^-1 @ parent_rest @ parent_P^-1 @ P`` for a child (``rest`` = ``bone.matrix_local``),
for bones that inherit their parent's rotation and scale (Blender's default, and forcerig's).

A mistake (no armature active, an unknown clip, a clip of another body plan, bones with no
readable roles) is one report and changes nothing; Ctrl-Z removes the action in one step.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import traceback

import bpy
import numpy as np
from bpy.props import BoolProperty, StringProperty

from forcerig.core.errors import ForcerigError, one_line

#: The clip files the file browser shows (forcerig.motion.read.CLIP_SUFFIXES).
FILE_GLOB = "*.bvh;*.glb;*.gltf;*.fbx"
#: A bone's location is keyed when it moves more than this fraction of the rig's size.
LOCATION_TOLERANCE = 1e-6


class AnimateMistake(Exception):
    """A mistake of the user's (the selection, the clip, the bones): reported in one line."""


@functools.lru_cache(maxsize=1)
def shipped_clips() -> tuple[tuple[str, tuple[str, ...]], ...]:
    """The shipped clips' names, each once, with the body plans each exists for, in the
    library's order (what ``forcerig clips`` lists); read once (menus redraw often)."""
    # start-up time: the library's index only (no scipy) when a menu or panel is drawn
    from forcerig.motion.library import library_entries

    out: dict[str, list[str]] = {}
    for entry in library_entries():
        out.setdefault(entry.name, []).append(entry.plan)
    return tuple((name, tuple(plans)) for name, plans in out.items())


# ---------------------------------------------------------------------------------------------
# The armature: its bones, rest matrices and roles.


@dataclasses.dataclass
class Bones:
    """An armature's bones in armature space.

    Attributes
    ----------
    object_name : str
    names : list of str, (j,)
    parents : (j,) int64, -1 for a root
    rest : (j, 4, 4) float64
        Each bone's ``matrix_local`` (its rest matrix, head at the translation).
    connected : (j,) bool
        The bone's head is held at its parent's tail (Blender ignores its location).
    roles : tuple of (str or None), (j,)
    plan : str or None
    up, front : (3,) float64 or None
        The body's orientation in armature space, where forcerig stored it.
    """

    object_name: str
    names: list
    parents: np.ndarray
    rest: np.ndarray
    connected: np.ndarray
    roles: tuple
    plan: str | None
    up: np.ndarray | None
    front: np.ndarray | None


def armature_of(context):
    """The armature to animate: the active object, or the armature the active mesh is
    skinned to (its Armature modifier's).

    Raises
    ------
    AnimateMistake
    """
    obj = context.active_object
    if obj is None:
        raise AnimateMistake("select an armature to animate (there is no active object)")
    if obj.type == "MESH":
        for modifier in obj.modifiers:
            if modifier.type == "ARMATURE" and modifier.object is not None \
                    and modifier.object.type == "ARMATURE":
                obj = modifier.object
                break
    if obj.type != "ARMATURE":
        kind = obj.type.lower().replace("_", " ")
        article = "an" if kind[0] in "aeiou" else "a"
        raise AnimateMistake(f"'{obj.name}' is {article} {kind}, not an armature: select an "
                             "armature to animate (Rig Selected Mesh makes one)")
    if obj.mode == "EDIT":
        raise AnimateMistake(f"'{obj.name}' is in Edit Mode: switch to Object or Pose Mode to "
                             "animate it")
    if not obj.data.bones:
        raise AnimateMistake(f"'{obj.name}' has no bones to animate")
    return obj


def _vector(value):
    try:
        out = np.asarray(list(value), dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return out if out.shape == (3,) and np.isfinite(out).all() and np.linalg.norm(out) > 0 \
        else None


def read_bones(armature) -> Bones:
    """The armature's bones, with the roles forcerig stored on them, else read from their
    names.

    Raises
    ------
    AnimateMistake
        No bone has a role.
    """
    bones = list(armature.data.bones)
    names = [b.name for b in bones]
    index = {name: i for i, name in enumerate(names)}
    parents = np.array([index[b.parent.name] if b.parent else -1 for b in bones], np.int64)
    rest = np.array([np.array(b.matrix_local, dtype=np.float64) for b in bones])
    connected = np.array([bool(b.use_connect) and b.parent is not None for b in bones])
    stored = [b.get("forcerig_role") for b in bones]
    plan = armature.get("forcerig_body_plan")
    plan = str(plan) if isinstance(plan, str) and plan and plan != "generic" else None
    up, front = _vector(armature.get("forcerig_body_up", ())), \
        _vector(armature.get("forcerig_body_front", ()))
    if up is None or front is None:
        up = front = None
    if any(isinstance(r, str) and r for r in stored):
        roles = tuple(r if isinstance(r, str) and r else None for r in stored)
    else:
        # start-up time: the names' reader (no scipy) on the first animate only
        from forcerig.body.names import roles_of

        # Blender's up (+Z of the scene) in armature space: the heights roles_of compares.
        world = np.array(armature.matrix_world, dtype=np.float64)[:3, :3]
        scene_up = np.linalg.solve(world, [0.0, 0.0, 1.0]) if np.linalg.det(world) else None
        roles = tuple(roles_of(names, parents, rest[:, :3, 3], plan,
                               up=scene_up if up is None else up))
    if all(r is None for r in roles):
        raise AnimateMistake(
            f"'{armature.name}': its bones have no roles and their names follow no convention "
            "forcerig reads (rig the mesh with Rig Selected Mesh, or name the bones as Mixamo, "
            "Unity, VRM, Unreal or Rigify do)")
    return Bones(armature.name, names, parents, rest, connected, roles, plan, up, front)


# ---------------------------------------------------------------------------------------------
# The clip, retargeted.


def read_clip_for(spec: str, bones: Bones):
    """The clip ``spec`` names (a shipped clip's name or a file), for the bones' body plan.

    Raises
    ------
    AnimateMistake
        No clip named, no such file or shipped clip, a file forcerig cannot read.
    """
    # start-up time: the clip readers (scipy) load on the first animate, not with the add-on
    from forcerig.motion.clip import plan_of_roles
    from forcerig.motion.read import read_clip

    if not spec:
        names = ", ".join(name for name, _ in shipped_clips())
        raise AnimateMistake(f"name a clip to animate with: a shipped clip ({names}) or a "
                             "BVH, glTF or FBX file")
    converter = None
    if os.path.splitext(spec)[1].lower() == ".fbx":
        # optional dependency: reading FBX runs a Blender executable (forcerig finds it)
        from forcerig.export.fbx import fbx_to_gltf as converter
    plan = bones.plan or plan_of_roles(bones.roles)
    try:
        return read_clip(spec, plan=plan, fbx_to_gltf=converter)
    except ForcerigError as error:
        raise AnimateMistake(one_line(str(error))) from None


def retarget_onto(bones: Bones, clip, feet: bool = True):
    """:func:`forcerig.motion.retarget.retarget` of ``clip`` onto the bones (armature space
    is the rig's world).

    Raises
    ------
    AnimateMistake
        A clip of another body plan, too few roles shared.
    """
    # start-up time: the retargeting (scipy) loads on the first animate
    from forcerig.motion.retarget import Target, retarget

    target = Target(names=tuple(bones.names), parents=bones.parents, roles=bones.roles,
                    bind=bones.rest, plan=bones.plan, up=bones.up, front=bones.front,
                    source=f"'{bones.object_name}'")
    try:
        return retarget(clip, target, feet=feet)
    except ForcerigError as error:
        raise AnimateMistake(one_line(str(error))) from None


def _rigid_inverse(m: np.ndarray) -> np.ndarray:
    """Inverses of ``(..., 4, 4)`` rigid matrices."""
    out = np.zeros_like(m)
    rotation = np.swapaxes(m[..., :3, :3], -1, -2)
    out[..., :3, :3] = rotation
    out[..., :3, 3] = -np.einsum("...ab,...b->...a", rotation, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def pose_bases(bones: Bones, motion) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's keyed transform, frame by frame, from the motion.

    Parameters
    ----------
    bones : Bones
    motion : forcerig.motion.retarget.Motion
        On the bones (its joints are the bones, in their order).

    Returns
    -------
    quaternions : (f, j, 4) float64
        ``rotation_quaternion`` (``w, x, y, z``), each bone's in one hemisphere from frame to
        frame (so that the interpolation between frames takes the short way).
    locations : (f, j, 3) float64
        ``location``, in the bone's rest frame.
    """
    # start-up time: scipy loads on the first animate
    from scipy.spatial.transform import Rotation

    n_f, n_j = motion.rotations.shape[:2]
    turn = Rotation.from_quat(motion.rotations.reshape(-1, 4)).as_matrix().reshape(
        n_f, n_j, 3, 3)
    posed = np.zeros((n_f, n_j, 4, 4))
    posed[..., :3, :3] = turn @ bones.rest[None, :, :3, :3]
    posed[..., :3, 3] = motion.positions
    posed[..., 3, 3] = 1.0
    rest_inverse = _rigid_inverse(bones.rest)
    basis = rest_inverse[None] @ posed                           # roots
    inner = np.flatnonzero(bones.parents >= 0)
    if len(inner):
        parent = bones.parents[inner]
        basis[:, inner] = (rest_inverse[inner] @ bones.rest[parent])[None] \
            @ _rigid_inverse(posed[:, parent]) @ posed[:, inner]
    quaternions = Rotation.from_matrix(basis[..., :3, :3].reshape(-1, 3, 3)).as_quat()
    quaternions = quaternions.reshape(n_f, n_j, 4)[..., [3, 0, 1, 2]]
    if n_f > 1:
        flips = np.einsum("fja,fja->fj", quaternions[1:], quaternions[:-1]) < 0
        sign = np.where(np.cumsum(flips, axis=0) % 2 == 1, -1.0, 1.0)
        quaternions[1:] *= sign[..., None]
    return quaternions, basis[..., :3, 3].copy()


# ---------------------------------------------------------------------------------------------
# The action.


def _linear() -> int:
    return bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value


def _fcurve_maker(action, armature):
    """``(new(data_path, index, group), slot)``: F-curves of a new action for the armature,
    in a layered action's channelbag (Blender 4.4 and later) or a legacy action's list."""
    if hasattr(action, "layers") and hasattr(action, "slots"):
        slot = action.slots.new(id_type="OBJECT", name=armature.name)
        strip = action.layers.new("Layer").strips.new(type="KEYFRAME")
        curves = strip.channelbag(slot, ensure=True).fcurves

        def new(path, index, group):
            return curves.new(path, index=index, group_name=group)
        return new, slot

    def new(path, index, group):
        return action.fcurves.new(path, index=index, action_group=group)
    return new, None


def _key(curve, frames: np.ndarray, values: np.ndarray, linear: int):
    n = len(frames)
    points = curve.keyframe_points
    points.add(n)
    co = np.empty(2 * n, dtype=np.float32)
    co[0::2], co[1::2] = frames, values
    points.foreach_set("co", co)
    points.foreach_set("interpolation", np.full(n, linear, dtype=np.int32))
    curve.update()


def write_action(armature, bones: Bones, name: str, quaternions, locations, first_frame: int):
    """A new action ``name`` keying the bones at ``first_frame`` and on, one key a frame:
    every bone's rotation, the location of the roots and of the loose bones that move.

    Returns
    -------
    action, slot
        The slot is None for a legacy action (Blender before 4.4).
    """
    n_f = quaternions.shape[0]
    frames = first_frame + np.arange(n_f, dtype=np.float64)
    size = float(np.ptp(bones.rest[:, :3, 3], axis=0).max()) or 1.0
    moves = np.abs(locations).max(axis=0).max(axis=1) > LOCATION_TOLERANCE * size
    keyed_location = (bones.parents < 0) | (moves & ~bones.connected)
    linear = _linear()
    action = bpy.data.actions.new(name)
    try:
        new, slot = _fcurve_maker(action, armature)
        for j, bone in enumerate(bones.names):
            path = f'pose.bones["{bpy.utils.escape_identifier(bone)}"]'
            for i in range(4):
                _key(new(path + ".rotation_quaternion", i, bone), frames, quaternions[:, j, i],
                     linear)
            if keyed_location[j]:
                for i in range(3):
                    _key(new(path + ".location", i, bone), frames, locations[:, j, i], linear)
    except Exception:
        bpy.data.actions.remove(action)
        raise
    return action, slot


def assign(context, armature, bones: Bones, action, slot, motion, first_frame: int):
    """The action on the armature (a previous one kept with a fake user, so that it is not
    lost on saving), its bones in quaternion rotation mode, the scene's frame range and
    frame rate the clip's. Returns the previous action's name or None."""
    data = armature.animation_data or armature.animation_data_create()
    previous = data.action
    if previous is not None and not previous.use_fake_user:
        previous.use_fake_user = True
    data.action = action
    if slot is not None and hasattr(data, "action_slot"):
        data.action_slot = slot
    for name in bones.names:
        pose_bone = armature.pose.bones[name]
        if pose_bone.rotation_mode != "QUATERNION":
            pose_bone.rotation_mode = "QUATERNION"
    scene = context.scene
    fps = float(motion.fps)
    scene.render.fps = max(1, int(round(fps)))
    scene.render.fps_base = scene.render.fps / fps
    scene.frame_start = first_frame
    scene.frame_end = first_frame + motion.n_frames - 1
    return previous.name if previous is not None else None


def animate(context, spec: str, feet: bool = True):
    """Everything the operator does: checks and reads first (a mistake changes nothing), then
    the action. Returns ``(armature, action, motion, previous action name)``."""
    armature = armature_of(context)
    bones = read_bones(armature)
    clip = read_clip_for(spec, bones)
    motion = retarget_onto(bones, clip, feet)
    quaternions, locations = pose_bases(bones, motion)
    first_frame = int(context.scene.frame_start)
    action, slot = write_action(armature, bones, motion.name or "clip", quaternions, locations,
                                first_frame)
    try:
        previous = assign(context, armature, bones, action, slot, motion, first_frame)
    except Exception:
        if armature.animation_data is not None and armature.animation_data.action == action:
            armature.animation_data.action = None
        bpy.data.actions.remove(action)
        raise
    return armature, action, motion, previous


# ---------------------------------------------------------------------------------------------
# The operator and its menu.


def _clip_search(self, context, edit_text):
    """The shipped clips, as the clip field suggests them (any file path is taken too)."""
    return [(name, "shipped clip for " + " and ".join(plans))
            for name, plans in shipped_clips() if edit_text.lower() in name.lower()]


class FORCERIG_OT_animate(bpy.types.Operator):
    """Retarget a clip onto the active armature: a new action, named after the clip"""

    bl_idname = "forcerig.animate"
    bl_label = "Animate Armature"
    bl_options = {"REGISTER", "UNDO"}

    clip: StringProperty(  # type: ignore[valid-type]
        name="Clip", default="walk", search=_clip_search, options={"SKIP_SAVE"},
        description="A shipped clip (walk, run, idle, jump, wave...) or a clip file "
                    "(BVH, glTF, GLB, FBX)")
    filepath: StringProperty(  # type: ignore[valid-type]
        name="Clip file", default="", subtype="FILE_PATH", options={"SKIP_SAVE"},
        description="A clip file (BVH, glTF, GLB, FBX); when set, used instead of Clip")
    filter_glob: StringProperty(default=FILE_GLOB,  # type: ignore[valid-type]
                                options={"HIDDEN", "SKIP_SAVE"})
    feet: BoolProperty(  # type: ignore[valid-type]
        name="Plant feet", default=True,
        description="Keep the feet where the clip holds them on the floor (two-bone IK)")

    def _fail(self, error):
        self.report({"ERROR"}, f"forcerig: {error}")
        return {"CANCELLED"}

    def invoke(self, context, event):
        """From a menu: a clip runs at once; no clip opens the file browser."""
        if not self.clip and not self.filepath:
            context.window_manager.fileselect_add(self)
            return {"RUNNING_MODAL"}
        return self.execute(context)

    def execute(self, context):
        spec = bpy.path.abspath(self.filepath) if self.filepath else self.clip.strip()
        try:
            armature, action, motion, previous = animate(context, spec, self.feet)
        except AnimateMistake as error:
            return self._fail(error)
        except Exception as error:  # a bug: one line to the user, the trace to the console
            traceback.print_exc()
            return self._fail(f"unexpected error (a bug; the console has the details): "
                              f"{type(error).__name__}: {error}".splitlines()[0])
        kept = f"; '{previous}' kept" if previous else ""
        self.report({"INFO"}, one_line(
            f"forcerig: '{armature.name}' animated with '{action.name}': {motion.n_frames} "
            f"frames at {motion.fps:g} fps{kept}"))
        return {"FINISHED"}


class FORCERIG_MT_animate(bpy.types.Menu):
    """The shipped clips and a clip file, each animating the active armature"""

    bl_idname = "FORCERIG_MT_animate"
    bl_label = "Animate with forcerig"

    def draw(self, context):
        draw_clip_buttons(self.layout)


def draw_clip_buttons(layout):
    """One button per shipped clip and one for a clip file (the file browser)."""
    for name, plans in shipped_clips():
        op = layout.operator(FORCERIG_OT_animate.bl_idname, text=name.capitalize(),
                             icon="ACTION")
        op.clip, op.filepath = name, ""
    op = layout.operator(FORCERIG_OT_animate.bl_idname, text="Clip File...",
                         icon="FILEBROWSER")
    op.clip, op.filepath = "", ""


CLASSES = (FORCERIG_OT_animate, FORCERIG_MT_animate)
