# SPDX-License-Identifier: GPL-3.0-or-later
"""forcerig in Blender: rig the selected mesh in one click, animate it with a clip.

Object > Animation > "Rig Selected Mesh (forcerig)" and the 3D view's sidebar (N) tab
"forcerig" run :func:`forcerig.rig` on the active mesh object as Blender shows it (modifiers
applied, in world space) and add an armature object with forcerig's bones (named as forcerig
names them), one vertex group per bone holding the skin weights, an Armature modifier, and the
mesh parented to the armature. Every option of :class:`forcerig.RigOptions` (and of its
:class:`forcerig.SkeletonOptions`) is a property of the operator, shown in its redo panel,
with the choices forcerig itself lists, so an option forcerig gains appears here too.

A mistake (nothing or no mesh selected, an empty or flat mesh, a voxel size too small, ...)
is one report and leaves the scene as it was; Ctrl-Z undoes a rig in one step. From the
interface the work runs in a background thread, with its stage and the seconds so far in the
status bar (Esc cancels); from a script (``bpy.ops.forcerig.rig()``) it runs at once.

``bpy.ops.forcerig.animate(clip="walk")`` (:mod:`.animate`; the same menu, "Animate with
forcerig", and sidebar tab) retargets a clip onto the active armature as a new action.
"""

from __future__ import annotations

import dataclasses
import re
import threading
import time
import traceback

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from mathutils.kdtree import KDTree

# forcerig's options, defaults and errors (light modules: the numerical stages load on the
# first rig).
import forcerig
from forcerig.body import roles
from forcerig.core import defaults
from forcerig.core.errors import one_line
from forcerig.core.options import RigOptions, SkeletonOptions, parse_memory_limit

from . import animate

#: The operator's options shown first in its redo panel; the rest go under "More options".
MAIN_OPTIONS = ("voxel_size", "body", "names", "up", "front", "binding", "placement", "method")

#: Where forcerig lists the choices of an option, by option name: a name of
#: ``forcerig.defaults`` or of ``forcerig.body.roles``; an option not listed here takes
#: ``FIELD.upper() + "S"`` of those modules when there is one.
CHOICES = {
    "backend": "RAY_BACKENDS",
    "directions": "DIRECTION_SETS",
    "max_refinement": "MAX_REFINEMENTS",
    "body": "BODY_CHOICES",
    "names": "NAMINGS",
    "up": "SIGNED_AXES",
    "front": "SIGNED_AXES",
}

#: Share of the progress bar each stage of forcerig.rig ends at (the rays take most time).
STAGE_END = {"load": 5, "voxelize": 15, "scene": 20, "rays": 70, "refine": 78, "skeleton": 88,
             "body": 92, "bind": 96, "finer voxels": 96}


class RigMistake(Exception):
    """A mistake of the user's (the selection, the mesh, an option): reported in one line."""


class _Cancelled(Exception):
    """Raised inside forcerig's progress callback to stop a run the user cancelled."""


# ---------------------------------------------------------------------------------------------
# The operator's properties, built from forcerig's options.


def _field_docs(cls) -> dict[str, str]:
    """Each attribute's first sentence from a numpydoc ``Attributes`` section (the tooltips)."""
    docs = {}
    for name, text in re.findall(r"(?m)^    (\w+) : [^\n]*\n((?:        [^\n]*\n?)+)",
                                 cls.__doc__ or ""):
        sentence = " ".join(text.split())
        sentence = re.split(r"(?<=[a-z)])\. ", sentence)[0].rstrip(".")
        docs[name] = sentence[:400]
    return docs


def _choices_for(name: str):
    """The values forcerig lists for an option (a tuple), or None when it lists none: the
    name in :data:`CHOICES`, else ``NAME + "S"`` or ``NAME`` of ``forcerig.core.defaults`` or
    ``forcerig.body.roles`` (``PLACEMENTS``, ``BINDINGS``, ``METHODS``...)."""
    wanted = [CHOICES[name]] if name in CHOICES else [name.upper() + "S", name.upper()]
    for attribute in wanted:
        for module in (defaults, roles):
            value = getattr(module, attribute, None)
            if isinstance(value, (tuple, list, dict)) and value:
                return tuple(value)
    return None


def option_fields():
    """``(owner, field, default)`` for every option of RigOptions and SkeletonOptions that
    the operator exposes (``owner`` is ``"rig"`` or ``"skeleton"``)."""
    out = []
    for owner, cls in (("rig", RigOptions), ("skeleton", SkeletonOptions)):
        for field in dataclasses.fields(cls):
            if field.name == "skeleton" or (owner == "skeleton" and field.name == "method"):
                continue  # the skeleton's method follows the rig's (forcerig.make_options)
            if field.default is not dataclasses.MISSING:
                default = field.default
            elif field.default_factory is not dataclasses.MISSING:
                default = field.default_factory()
            else:
                continue
            out.append((owner, field.name, default))
    return out


def _label(name: str) -> str:
    return name.replace("_", " ").capitalize()


def option_properties() -> dict:
    """Blender properties for the options, keyed by the option's name."""
    docs = {**_field_docs(SkeletonOptions), **_field_docs(RigOptions)}
    props = {}
    for owner, name, default in option_fields():
        description = docs.get(name, "")
        choices = _choices_for(name)
        common = dict(name=_label(name), description=description)
        if default is None:
            # An optional file (the body tables): a path, empty for forcerig's own.
            props[name] = StringProperty(default="", subtype="FILE_PATH", **common)
        elif name == "memory_limit":
            # Bytes do not fit a Blender integer: a size as forcerig reads it ("2GiB").
            text = default if isinstance(default, str) else f"{default / 2**30:g}GiB"
            props[name] = StringProperty(default=text, **common)
        elif choices is not None and not isinstance(default, bool) and (
                default in choices or isinstance(default, str)):
            # A default outside the list ("auto" before the plans) comes first.
            listed = ([] if default in choices else [default]) + list(choices)
            items = [(str(c), str(c), "") for c in listed]
            props[name] = EnumProperty(items=items, default=str(default), **common)
        elif isinstance(default, bool):
            props[name] = BoolProperty(default=default, **common)
        elif isinstance(default, int):
            props[name] = IntProperty(default=default, min=0, **common)
        elif isinstance(default, float):
            if name == "voxel_size":
                props[name] = FloatProperty(default=default, min=1e-4, max=0.5, soft_min=0.002,
                                            soft_max=0.1, step=0.1, precision=5, **common)
            else:
                props[name] = FloatProperty(default=default, min=0.0, precision=3, **common)
        elif isinstance(default, str):
            props[name] = StringProperty(default=default, **common)
    return props


def _value(name: str, value, default):
    """The operator's property value as forcerig takes it (an enum of numbers is a number, an
    empty path None)."""
    if default is None:
        return value or None
    if isinstance(default, bool) or not isinstance(value, str) or name == "memory_limit":
        return value
    if isinstance(default, int):
        return int(value)
    if isinstance(default, float):
        return float(value)
    return value


def _is_default(value, default) -> bool:
    """Whether a property holds forcerig's default: a float property stores 32 bits, so
    0.15 comes back as 0.15000000596..."""
    if isinstance(default, float) and isinstance(value, float):
        return abs(value - default) <= 1e-6 * max(1.0, abs(default))
    return value == default


def overrides_of(operator) -> dict:
    """The forcerig.rig keywords of the operator's properties that differ from forcerig's
    defaults: what is left at its default is forcerig's own (bit for bit the command line's
    run, and ``method="paper"`` still brings the paper's binding)."""
    out = {}
    for _owner, name, default in option_fields():
        value = getattr(operator, name, None)
        if value is None:
            continue
        value = _value(name, value, default)
        if name == "memory_limit":
            try:
                same = parse_memory_limit(value) == parse_memory_limit(default)
            except Exception:  # an unreadable size: forcerig reports it
                same = False
        else:
            same = _is_default(value, default)
        if not same:
            out[name] = value
    return out


# ---------------------------------------------------------------------------------------------
# The three steps: read the mesh (checks first), run forcerig, build the armature.


@dataclasses.dataclass
class MeshInput:
    object_name: str
    vertices: np.ndarray   # (n, 3) world space, the evaluated mesh
    faces: np.ndarray      # (m, 3) triangles of the evaluated mesh
    n_original: int        # vertices of the object's own mesh


def read_mesh(context) -> MeshInput:
    """The active object's evaluated mesh (modifiers applied) in world space, triangulated.

    Raises
    ------
    RigMistake
        No active object, not a mesh, in Edit Mode, no faces, already holding a vertex group
        of the name a bone would get is found later (see :func:`build_rig`).
    """
    obj = context.active_object
    if obj is None:
        raise RigMistake("select a mesh object to rig (there is no active object)")
    if obj.type != "MESH":
        kind = obj.type.lower().replace("_", " ")
        article = "an" if kind[0] in "aeiou" else "a"
        raise RigMistake(f"'{obj.name}' is {article} {kind}, not a mesh: select a mesh "
                         "object to rig")
    if obj.mode != "OBJECT":
        raise RigMistake(f"'{obj.name}' is in {obj.mode.replace('_', ' ').title()} mode: "
                         "switch to Object Mode to rig it")
    depsgraph = context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        mesh.calc_loop_triangles()
        n, m = len(mesh.vertices), len(mesh.loop_triangles)
        if n == 0 or m == 0:
            raise RigMistake(f"'{obj.name}' has no faces to rig" if n else
                             f"'{obj.name}' is an empty mesh: nothing to rig")
        co = np.empty(n * 3, dtype=np.float64)
        mesh.vertices.foreach_get("co", co)
        faces = np.empty(m * 3, dtype=np.int64)
        mesh.loop_triangles.foreach_get("vertices", faces)
        world = np.array(evaluated.matrix_world, dtype=np.float64)
    finally:
        evaluated.to_mesh_clear()
    co = co.reshape(n, 3) @ world[:3, :3].T + world[:3, 3]
    return MeshInput(obj.name, co, faces.reshape(m, 3), len(obj.data.vertices))


def run_forcerig(mesh: MeshInput, overrides: dict, progress=None):
    """forcerig.rig on the mesh; a forcerig error becomes a :class:`RigMistake` naming the
    object."""
    try:
        return forcerig.rig((mesh.vertices, mesh.faces), progress=progress, **overrides)
    except forcerig.ForcerigError as error:
        message = getattr(error, "message", None) or str(error)
        raise RigMistake(one_line(f"'{mesh.object_name}': {message}")) from None


def _main_child(children, parent_count):
    """For each joint, the child its bone points to: the child with the most descendants (the
    main line: a spine before a tail), or None for a leaf."""
    size = [1] * len(children)
    for joint in reversed(parent_count):
        for child in children[joint]:
            size[joint] += size[child]
    return [max(kids, key=lambda k: (size[k], -k)) if kids else None for kids in children]


def bone_layout(positions: np.ndarray, parents: np.ndarray):
    """Bone heads and tails and which bones connect to their parent.

    Each joint's bone runs from the joint toward its main child (:func:`_main_child`); a leaf
    bone continues its parent's direction for half its parent's length; a lone root points up
    (+Z) a tenth of the model's size.

    Parameters
    ----------
    positions : (j, 3) float64
    parents : (j,) int64, -1 for the root

    Returns
    -------
    heads, tails : (j, 3) float64
    connected : (j,) bool
        The bone starts at its parent's tail.
    """
    j = len(positions)
    children = [[] for _ in range(j)]
    for child, parent in enumerate(parents):
        if parent >= 0:
            children[parent].append(child)
    # Parent-before-child order.
    order, stack = [], [i for i in range(j) if parents[i] < 0]
    while stack:
        joint = stack.pop()
        order.append(joint)
        stack.extend(children[joint])
    main = _main_child(children, order)
    extent = float(np.ptp(positions, axis=0).max()) if j > 1 else 0.0
    shortest = max(extent * 1e-3, 1e-4)
    heads = positions.astype(np.float64).copy()
    tails = heads.copy()
    for joint in order:
        if main[joint] is not None:
            tails[joint] = positions[main[joint]]
        elif parents[joint] >= 0:
            along = positions[joint] - positions[parents[joint]]
            length = np.linalg.norm(along)
            tails[joint] = positions[joint] + (along / length * 0.5 * length if length > 0
                                               else [0, 0, shortest])
        else:
            tails[joint] = positions[joint] + [0, 0, max(extent * 0.1, 0.1)]
        if np.linalg.norm(tails[joint] - heads[joint]) < shortest:
            tails[joint] = heads[joint] + [0, 0, shortest]
    connected = np.array([parents[i] >= 0 and main[parents[i]] == i for i in range(j)])
    return heads, tails, connected


def build_rig(context, mesh: MeshInput, result) -> bpy.types.Object:
    """The armature object, vertex groups, Armature modifier and parenting for a forcerig
    result on ``mesh``'s object; returns the armature object.

    Raises
    ------
    RigMistake
        The mesh changed since it was read, or already has a vertex group named as a bone.
    """
    obj = bpy.data.objects.get(mesh.object_name)
    if obj is None or obj.type != "MESH" or len(obj.data.vertices) != mesh.n_original:
        raise RigMistake(f"'{mesh.object_name}' changed while it was being rigged: rig it again")
    skeleton, binding = result.skeleton, result.binding
    names = [str(n) for n in skeleton.names]
    taken = [n for n in names if n in obj.vertex_groups]
    if taken:
        raise RigMistake(f"'{obj.name}' already has a vertex group '{taken[0]}', the name of a "
                         "bone: remove its old groups (or rig a copy) first")

    heads, tails, connected = bone_layout(np.asarray(skeleton.positions),
                                          np.asarray(skeleton.parents))
    weights = _weights_on_original(obj, mesh, binding)

    created = []
    try:
        data = bpy.data.armatures.new(f"{obj.name} rig")
        created.append(data)
        armature = bpy.data.objects.new(f"{obj.name} rig", data)
        created.append(armature)
        collection = obj.users_collection[0] if obj.users_collection else context.collection
        collection.objects.link(armature)
        armature.show_in_front = True
        if obj.parent is not None:
            armature.parent = obj.parent
            armature.matrix_parent_inverse = obj.parent.matrix_world.inverted()
        _add_bones(context, armature, names, heads, tails, connected,
                   np.asarray(skeleton.parents), getattr(skeleton, "roles", None))
        armature["forcerig_version"] = _forcerig_version()
        body = getattr(result, "body", None)
        if body is not None and getattr(body, "plan", None):
            armature["forcerig_body_plan"] = str(body.plan)
            # The body's orientation, in armature space (world space when rigged): what
            # forcerig.animate retargets with, as forcerig's own .glb keeps it.
            for key in ("up", "front"):
                value = getattr(body, key, None)
                if value is not None:
                    armature[f"forcerig_body_{key}"] = [float(v) for v in np.asarray(value)]

        groups = [obj.vertex_groups.new(name=name) for name in names]
        for joint_column, weight_column in zip(weights[0].T, weights[1].T):
            for vertex, (joint, weight) in enumerate(zip(joint_column.tolist(),
                                                         weight_column.tolist())):
                if weight > 0:
                    groups[joint].add((vertex,), weight, "ADD")
        modifier = obj.modifiers.new(name="forcerig", type="ARMATURE")
        modifier.object = armature
        # First in the stack: the mesh's own modifiers then act on the posed mesh.
        obj.modifiers.move(len(obj.modifiers) - 1, 0)
        world = obj.matrix_world.copy()
        obj.parent = armature
        obj.matrix_parent_inverse = armature.matrix_world.inverted()
        obj.matrix_world = world
    except Exception:
        for group in [g for g in obj.vertex_groups if g.name in names]:
            obj.vertex_groups.remove(group)
        for modifier in [m for m in obj.modifiers if m.type == "ARMATURE"
                         and m.object is not None and m.object in created]:
            obj.modifiers.remove(modifier)
        for block in reversed(created):
            if isinstance(block, bpy.types.Object):
                bpy.data.objects.remove(block)
            else:
                bpy.data.armatures.remove(block)
        raise
    for other in context.view_layer.objects:
        if other.select_get():
            other.select_set(False)
    armature.select_set(True)
    context.view_layer.objects.active = armature
    return armature


def _forcerig_version() -> str:
    return forcerig.__version__


def _add_bones(context, armature, names, heads, tails, connected, parents, roles):
    """Edit bones of ``armature`` (at the world origin: armature space is world space)."""
    view_layer = context.view_layer
    previous = view_layer.objects.active
    view_layer.objects.active = armature
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        bones = armature.data.edit_bones
        made = []
        for name, head, tail in zip(names, heads.tolist(), tails.tolist()):
            bone = bones.new(name)
            bone.head, bone.tail = head, tail
            made.append(bone)
        for joint, parent in enumerate(parents.tolist()):
            if parent >= 0:
                made[joint].parent = made[parent]
                made[joint].use_connect = bool(connected[joint])
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
        view_layer.objects.active = previous
    if roles is not None:
        for name, role in zip(names, roles):
            if role:
                armature.data.bones[name]["forcerig_role"] = str(role)


def _weights_on_original(obj, mesh: MeshInput, binding):
    """The binding's ``(joints, weights)`` rows for the object's own vertices: the evaluated
    mesh's rows when it has the same vertices (no modifier, or modifiers that only move
    them), else each original vertex takes the row of the nearest evaluated vertex."""
    joints, weights = np.asarray(binding.joints), np.asarray(binding.weights)
    if len(mesh.vertices) == mesh.n_original:
        return joints, weights
    tree = KDTree(len(mesh.vertices))
    for i, point in enumerate(mesh.vertices.tolist()):
        tree.insert(point, i)
    tree.balance()
    world = obj.matrix_world
    nearest = np.array([tree.find(world @ v.co)[1] for v in obj.data.vertices], dtype=np.int64)
    return joints[nearest], weights[nearest]


# ---------------------------------------------------------------------------------------------
# Progress.


class Progress:
    """forcerig's ``progress(stage, done, total)`` as a percentage and a status line; safe to
    call from the worker thread (it only stores numbers), read by the main thread."""

    def __init__(self):
        self.stage, self.done, self.total = "starting", 0, 1
        self.started = time.perf_counter()
        self.cancelled = False

    def __call__(self, stage, done, total):
        if self.cancelled:
            raise _Cancelled()
        self.stage, self.done, self.total = stage, done, max(total, 1)

    def percent(self) -> float:
        ends = list(STAGE_END.values())
        end = STAGE_END.get(self.stage, 0)
        begin = max([e for e in ends if e < end], default=0) if end else 0
        return begin + (end - begin) * min(self.done / self.total, 1.0)

    def text(self) -> str:
        seconds = time.perf_counter() - self.started
        # The first run of a fresh install compiles forcerig's kernels: say so, not silence.
        note = " (the first run compiles forcerig's kernels)" if seconds > 5 else ""
        return (f"forcerig: {self.stage} {self.percent():.0f}% - {seconds:.0f} s{note}"
                "   Esc to cancel")


def _status(context, text):
    workspace = getattr(context, "workspace", None)
    if workspace is not None:
        workspace.status_text_set(text)
    area = getattr(context, "area", None)
    if area is not None and area.type == "VIEW_3D":
        area.header_text_set(text)


# ---------------------------------------------------------------------------------------------
# Operators and UI.


class FORCERIG_OT_rig(bpy.types.Operator):
    """Rig the active mesh: an armature with forcerig's skeleton and the mesh skinned to it"""

    bl_idname = "forcerig.rig"
    bl_label = "Rig Selected Mesh"
    bl_options = {"REGISTER", "UNDO"}

    show_more: BoolProperty(name="More options", default=False,
                            options={"SKIP_SAVE"})  # type: ignore[valid-type]

    _job = None

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        names = [name for _owner, name, _default in option_fields()]
        for name in MAIN_OPTIONS:
            if name in names:
                layout.prop(self, name)
        layout.prop(self, "show_more")
        if self.show_more:
            for name in names:
                if name not in MAIN_OPTIONS:
                    layout.prop(self, name)

    def _fail(self, error: Exception):
        self.report({"ERROR"}, f"forcerig: {error}")
        return {"CANCELLED"}

    def _apply(self, context, mesh, result):
        armature = build_rig(context, mesh, result)
        n = result.skeleton.n_joints
        self.report({"INFO"}, f"forcerig: '{mesh.object_name}' rigged with {n} bones "
                              f"('{armature.name}')")
        return {"FINISHED"}

    def execute(self, context):
        """The run from a script or the redo panel: at once, with the cursor's progress."""
        window_manager = context.window_manager
        progress = Progress()
        window_manager.progress_begin(0, 100)

        def report(stage, done, total):
            progress(stage, done, total)
            window_manager.progress_update(progress.percent())

        try:
            mesh = read_mesh(context)
            result = run_forcerig(mesh, overrides_of(self), report)
            return self._apply(context, mesh, result)
        except RigMistake as error:
            return self._fail(error)
        except Exception as error:  # a bug: one line to the user, the trace to the console
            traceback.print_exc()
            return self._fail(f"unexpected error (a bug; the console has the details): "
                              f"{type(error).__name__}: {error}".splitlines()[0])
        finally:
            window_manager.progress_end()

    def invoke(self, context, event):
        """The run from the interface: forcerig works in a thread while Blender stays
        responsive, showing the stage and the seconds so far."""
        try:
            mesh = read_mesh(context)
        except RigMistake as error:
            return self._fail(error)
        job = RigJob(mesh, overrides_of(self))
        job.start()
        self._job = job
        window_manager = context.window_manager
        window_manager.progress_begin(0, 100)
        self._timer = window_manager.event_timer_add(0.2, window=context.window)
        window_manager.modal_handler_add(self)
        _status(context, job.progress.text())
        return {"RUNNING_MODAL"}

    def _finish(self, context):
        window_manager = context.window_manager
        window_manager.event_timer_remove(self._timer)
        window_manager.progress_end()
        _status(context, None)

    def modal(self, context, event):
        job = self._job
        if event.type == "ESC":
            job.progress.cancelled = True
            self._finish(context)
            self.report({"WARNING"}, "forcerig: cancelled; nothing was changed")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if job.is_alive():
            context.window_manager.progress_update(job.progress.percent())
            _status(context, job.progress.text())
            return {"RUNNING_MODAL"}
        self._finish(context)
        try:
            result = job.outcome()
            return self._apply(context, job.mesh, result)
        except RigMistake as error:
            return self._fail(error)
        except Exception as error:
            traceback.print_exc()
            return self._fail(f"unexpected error (a bug; the console has the details): "
                              f"{type(error).__name__}: {error}".splitlines()[0])


class RigJob(threading.Thread):
    """forcerig.rig in a thread; :meth:`outcome` gives its result or raises its error."""

    def __init__(self, mesh: MeshInput, overrides: dict):
        super().__init__(name="forcerig", daemon=True)
        self.mesh, self.overrides = mesh, overrides
        self.progress = Progress()
        self._result = self._error = None

    def run(self):
        try:
            self._result = run_forcerig(self.mesh, self.overrides, self.progress)
        except BaseException as error:  # handed to the main thread by outcome()
            self._error = error

    def outcome(self):
        if self._error is not None:
            if isinstance(self._error, _Cancelled):
                raise RigMistake("cancelled; nothing was changed")
            raise self._error
        return self._result


class VIEW3D_PT_forcerig(bpy.types.Panel):
    bl_label = "forcerig"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "forcerig"

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        if obj is not None and obj.type == "ARMATURE":
            layout.label(text=obj.name, icon="ARMATURE_DATA")
            layout.label(text="Animate with a clip:")
            animate.draw_clip_buttons(layout.column(align=True))
            return
        if obj is None or obj.type != "MESH":
            layout.label(text="Select a mesh object", icon="INFO")
        else:
            layout.label(text=obj.name, icon="MESH_DATA")
        layout.operator(FORCERIG_OT_rig.bl_idname, icon="ARMATURE_DATA")
        if obj is not None and any(m.type == "ARMATURE" and m.object is not None
                                   for m in obj.modifiers):
            layout.menu(animate.FORCERIG_MT_animate.bl_idname, icon="ACTION")


def _menu(self, context):
    self.layout.separator()
    self.layout.operator(FORCERIG_OT_rig.bl_idname, text="Rig Selected Mesh (forcerig)",
                         icon="ARMATURE_DATA")
    self.layout.menu(animate.FORCERIG_MT_animate.bl_idname, icon="ACTION")


CLASSES = (FORCERIG_OT_rig, *animate.CLASSES, VIEW3D_PT_forcerig)


def register():
    # forcerig's options become the operator's properties (built now: forcerig's own lists).
    FORCERIG_OT_rig.__annotations__.update(option_properties())
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.VIEW3D_MT_object_animation.append(_menu)


def unregister():
    bpy.types.VIEW3D_MT_object_animation.remove(_menu)
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
