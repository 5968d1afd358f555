"""Install the forcerig extension zip in Blender (the ``bpy`` module), use it as an artist
would, and report what happened.

Run with the Blender venv's Python, in background mode, with ``BLENDER_USER_RESOURCES``
pointing at an empty folder (the extension is installed there, not in the user's Blender)::

    .venv-blender/bin/python tests/blender_addon_probe.py ZIP MESH.obj CLIP.bvh

Prints one line ``FORCERIG_ADDON {json}`` with:

- ``install``: the operator's result, whether the add-on is enabled, and the numpy Blender
  runs after the install (its version and whether it is still Blender's own);
- ``mistakes``: for each mistake (no active object, a camera, an empty mesh, a flat mesh, a
  voxel size too small), the operator's outcome, its report, and whether the scene changed;
- ``rig``: the first click's seconds, the armature's bones (names, parents, heads in world
  space), each vertex's summed weight, the modifier and parent, whether the mesh's own
  vertices or faces changed;
- ``pose``: the bone posed and the largest distance of the deformed vertices from where a rigid
  motion puts those fully in its subtree and from their rest for those with no weight in it;
- ``animate_mistakes``: for each mistake of ``forcerig.animate`` (no armature active, a mesh
  with no armature, an unknown clip, a missing clip file, a clip of another body plan, an
  armature with no readable roles), the outcome, its report, and whether the scene changed;
- ``animate``: ``forcerig.animate(clip="walk")`` on the rig: its CPU and wall seconds, the
  actions it made, the one assigned, its F-curves' key counts, the scene's frame range and
  rate, the bones' rest matrices and posed matrices (armature space) at a few frames, and how
  far the skinned mesh moves;
- ``names``: the walk on the moved rig with its stored roles, and again with the roles read
  from its bone names (:func:`names_check`): how far apart the poses are;
- ``file``: ``forcerig.animate(filepath=CLIP.bvh)`` on the moved rig: the action's name, its
  keys per F-curve, the scene's frame count and rate;
- ``animate_undo``: the scene after ``ed.undo`` of the animate (as before it, no new action);
- ``undo``: the scene after ``ed.undo`` of the rig (no armature, no vertex group, no
  modifier);
- ``moved``: the same mesh under a world transform (translation and uniform scale): its bones'
  heads, to compare with the first rig's transformed.

Undo in background mode: Blender starts there without an undo stack (``ed.undo`` refuses
with "call ed.undo_push() to explicitly initialize"), and an operator called from Python pushes
no undo step unless asked (the ``undo`` argument, True when the interface runs it). So the probe
pushes the initial step and calls the operator as the interface does:
``bpy.ops.forcerig.rig("EXEC_DEFAULT", True)``.
"""

import hashlib
import json
import math
import sys
import time

import bpy
import numpy as np
from mathutils import Matrix, Quaternion

EXTENSION = "bl_ext.user_default.forcerig_blender"


def snapshot():
    """Everything a failed run must leave as it was: objects, data blocks, each mesh's
    vertices, vertex groups, modifiers and parent, the selection and the active object."""
    state = {
        "objects": sorted((o.name, o.type, o.parent.name if o.parent else None,
                           [round(x, 9) for row in o.matrix_world for x in row])
                          for o in bpy.data.objects),
        "armatures": sorted(a.name for a in bpy.data.armatures),
        "meshes": sorted(m.name for m in bpy.data.meshes),
        "actions": sorted(a.name for a in bpy.data.actions),
        "animated": sorted((o.name, o.animation_data.action.name) for o in bpy.data.objects
                           if o.animation_data and o.animation_data.action),
        "scene": [bpy.context.scene.frame_start, bpy.context.scene.frame_end,
                  bpy.context.scene.render.fps, bpy.context.scene.render.fps_base],
        "selected": sorted(o.name for o in bpy.context.view_layer.objects if o.select_get()),
        "active": getattr(bpy.context.view_layer.objects.active, "name", None),
    }
    for obj in bpy.data.objects:
        if obj.type == "MESH":
            co = np.empty(len(obj.data.vertices) * 3)
            obj.data.vertices.foreach_get("co", co)
            state[obj.name] = {
                "vertices": hashlib.sha256(co.tobytes()).hexdigest(),
                "polygons": len(obj.data.polygons),
                "vertex_groups": [g.name for g in obj.vertex_groups],
                "modifiers": [m.type for m in obj.modifiers],
            }
    return state


def call_rig(**options):
    """The operator as the interface calls it (with an undo step): ``(result, reports)``; an
    ERROR report reaches Python as a RuntimeError holding the report's text."""
    try:
        result = bpy.ops.forcerig.rig("EXEC_DEFAULT", True, **options)
        return sorted(result), None
    except RuntimeError as error:
        return ["CANCELLED"], str(error)


def call_animate(**options):
    """``forcerig.animate`` as the interface calls it (with an undo step)."""
    try:
        result = bpy.ops.forcerig.animate("EXEC_DEFAULT", True, **options)
        return sorted(result), None
    except RuntimeError as error:
        return ["CANCELLED"], str(error)


def make_active(obj):
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    if obj is not None:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


def mesh_object(name, vertices, faces):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(vertices, [], faces)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def remove(obj):
    data = obj.data
    bpy.data.objects.remove(obj)
    if isinstance(data, bpy.types.Mesh):
        bpy.data.meshes.remove(data)
    elif isinstance(data, bpy.types.Camera):
        bpy.data.cameras.remove(data)


def try_mistakes(subject):
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    bpy.context.scene.collection.objects.link(camera)
    empty = mesh_object("Empty mesh", [], [])
    flat = mesh_object("Plane", [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)],
                       [(0, 1, 2), (0, 2, 3)])
    cases = [("no active object", None, {}), ("a camera", camera, {}),
             ("an empty mesh", empty, {}), ("a flat mesh", flat, {}),
             ("a voxel size too small", subject, {"voxel_size": 1e-4})]
    out = []
    for label, obj, options in cases:
        make_active(obj)
        before = snapshot()
        started = time.perf_counter()
        result, message = call_rig(**options)
        out.append({"case": label, "result": result, "message": message,
                    "seconds": time.perf_counter() - started,
                    "unchanged": snapshot() == before})
    for obj in (camera, empty, flat):
        remove(obj)
    bpy.context.view_layer.update()  # the view layer's object list forgets the removed ones
    return out


def armature_object(name, bones):
    """An armature of ``bones`` ``[(name, head, tail, parent index or None)]``."""
    obj = bpy.data.objects.new(name, bpy.data.armatures.new(name))
    bpy.context.scene.collection.objects.link(obj)
    make_active(obj)
    bpy.ops.object.mode_set(mode="EDIT")
    made = []
    for bone_name, head, tail, parent in bones:
        bone = obj.data.edit_bones.new(bone_name)
        bone.head, bone.tail = head, tail
        if parent is not None:
            bone.parent = made[parent]
        made.append(bone)
    bpy.ops.object.mode_set(mode="OBJECT")
    return obj


def try_animate_mistakes(armature):
    unnamed = armature_object("Unnamed", [("Bone", (0, 0, 0), (0, 0, 1), None),
                                          ("Bone.001", (0, 0, 1), (0, 0, 2), 0),
                                          ("Bone.002", (0, 0, 2), (0, 0, 3), 1)])
    cube = mesh_object("Cube", [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)],
                       [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)])
    cases = [("no armature active", None, {"clip": "walk"}),
             ("a mesh with no armature", cube, {"clip": "walk"}),
             ("an unknown clip", armature, {"clip": "moonwalk"}),
             ("a missing clip file", armature, {"filepath": "/nonexistent/mocap.bvh"}),
             ("a clip of another body plan", armature, {"clip": "gallop"}),
             ("an armature with no readable roles", unnamed, {"clip": "walk"})]
    out = []
    for label, obj, options in cases:
        make_active(obj)
        before = snapshot()
        result, message = call_animate(**options)
        out.append({"case": label, "result": result, "message": message,
                    "unchanged": snapshot() == before})
    data = unnamed.data
    bpy.data.objects.remove(unnamed)
    bpy.data.armatures.remove(data)
    remove(cube)
    bpy.context.view_layer.update()
    return out


def fcurves_of(action):
    """Every F-curve of an action, layered (Blender 4.4 and later) or legacy."""
    if hasattr(action, "layers"):
        return [curve for layer in action.layers for strip in layer.strips
                for bag in strip.channelbags for curve in bag.fcurves]
    return list(action.fcurves)


def animate_check(subject, armature):
    """``forcerig.animate(clip="walk")`` on the rig, and what it made."""
    make_active(armature)
    rest_mesh = world_vertices(subject, evaluated=True)
    actions_before = {a.name for a in bpy.data.actions}
    cpu, wall = time.process_time(), time.perf_counter()
    result, message = call_animate(clip="walk")
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    out = {"result": result, "message": message, "cpu_seconds": cpu, "seconds": wall,
           "new_actions": sorted(a.name for a in bpy.data.actions
                                 if a.name not in actions_before)}
    data = armature.animation_data
    action = data.action if data is not None else None
    if action is None:
        return out
    scene = bpy.context.scene
    curves = fcurves_of(action)
    out.update({
        "assigned": action.name,
        "slot": getattr(getattr(data, "action_slot", None), "identifier", None),
        "fcurves": len(curves),
        "key_counts": sorted({len(c.keyframe_points) for c in curves}),
        "keyed_bones": len({c.data_path.split('"')[1] for c in curves}),
        "first_key": min(c.keyframe_points[0].co[0] for c in curves),
        "frame_start": scene.frame_start, "frame_end": scene.frame_end,
        "fps": scene.render.fps / scene.render.fps_base,
        "rotation_modes": sorted({b.rotation_mode for b in armature.pose.bones}),
        "names": [b.name for b in armature.data.bones],
        "rest": [[list(row) for row in b.matrix_local] for b in armature.data.bones],
    })
    n = scene.frame_end - scene.frame_start + 1
    frames = sorted({0, n // 4, n // 2, (3 * n) // 4, n - 1})
    posed, moves = [], []
    extent = float(np.ptp(rest_mesh, axis=0).max())
    for k in frames:
        scene.frame_set(scene.frame_start + k)
        posed.append([[list(row) for row in armature.pose.bones[b.name].matrix]
                      for b in armature.data.bones])
        step = world_vertices(subject, evaluated=True) - rest_mesh
        # how far it goes, and how far it goes otherwise than all together (its shape)
        moves.append([float(np.linalg.norm(step, axis=1).max()) / extent,
                      float(np.linalg.norm(step - step.mean(axis=0), axis=1).max()) / extent])
    scene.frame_set(scene.frame_start)
    out.update({"frames": frames, "posed": posed, "mesh_moves": moves})
    return out


def names_check(armature):
    """The same clip on the same bones, with the roles forcerig stored and with the roles read
    from the bone names (the custom properties removed, the armature stood up in Blender's
    +Z, the up an armature without forcerig's body is taken to have): the same poses."""
    make_active(armature)
    bpy.context.scene.frame_start = 1

    def posed():
        out = []
        for k in (1, 10, 20, 30):
            bpy.context.scene.frame_set(k)
            out.append([np.array(armature.pose.bones[b.name].matrix) for b in armature.data.bones])
        return np.array(out)

    stored, _ = call_animate(clip="walk")
    with_roles = posed()
    for bone in armature.data.bones:
        del bone["forcerig_role"]
    for key in ("forcerig_body_plan", "forcerig_body_up", "forcerig_body_front"):
        del armature[key]
    armature.matrix_world = Matrix.Rotation(math.radians(90.0), 4, "X")
    result, message = call_animate(clip="walk")
    from_names = posed()
    size = float(np.ptp(with_roles[0, :, :3, 3], axis=0).max())
    return {"stored_result": stored, "result": result, "message": message,
            "action": armature.animation_data.action.name,
            "difference": float(np.abs(with_roles - from_names).max()) / size,
            "moves": float(np.abs(with_roles[-1] - with_roles[0]).max()) / size}


def weights_of(obj, names):
    """``(n_vertices, n_bones)`` weights of the object's vertex groups named as the bones."""
    index = {g.index: names.index(g.name) for g in obj.vertex_groups if g.name in names}
    out = np.zeros((len(obj.data.vertices), len(names)))
    for vertex in obj.data.vertices:
        for element in vertex.groups:
            if element.group in index:
                out[vertex.index, index[element.group]] += element.weight
    return out


def world_vertices(obj, evaluated=False):
    if evaluated:
        depsgraph = bpy.context.evaluated_depsgraph_get()
        source = obj.evaluated_get(depsgraph)
        mesh = source.to_mesh()
    else:
        source, mesh = obj, obj.data
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    world = np.array(source.matrix_world)
    if evaluated:
        source.to_mesh_clear()
    co = co.reshape(-1, 3)
    return co @ world[:3, :3].T + world[:3, 3]


def bones_of(armature):
    world = armature.matrix_world
    bones = armature.data.bones
    return {"names": [b.name for b in bones],
            "parents": [b.parent.name if b.parent else None for b in bones],
            "heads": [list(world @ b.head_local) for b in bones]}


def pose_check(obj, armature):
    """Rotate the bone whose subtree holds the most vertices fully (but not all) by 40 degrees
    and measure the deformed mesh against the rigid motion it implies."""
    bones = armature.data.bones
    names = [b.name for b in bones]
    weights = weights_of(obj, names)
    subtree = {}
    for bone in bones:
        members = [names.index(b.name) for b in [bone, *bone.children_recursive]]
        subtree[bone.name] = weights[:, members].sum(axis=1)
    full = {name: int((share > 1 - 1e-6).sum()) for name, share in subtree.items()}
    candidates = [n for n in names if 0 < full[n] < len(weights) // 2]
    name = max(candidates, key=lambda n: (full[n], n))
    rest = world_vertices(obj, evaluated=True)
    pose_bone = armature.pose.bones[name]
    pose_bone.rotation_mode = "QUATERNION"
    pose_bone.rotation_quaternion = Quaternion((1.0, 0.0, 0.0), math.radians(40.0))
    bpy.context.view_layer.update()
    posed = world_vertices(obj, evaluated=True)
    # The bone's motion in world space: posed matrix times the inverse of its rest matrix.
    motion = np.array(armature.matrix_world @ pose_bone.matrix @ bones[name].matrix_local.inverted()
                      @ armature.matrix_world.inverted())
    expected = rest @ motion[:3, :3].T + motion[:3, 3]
    share = subtree[name]
    inside, outside = share > 1 - 1e-6, share < 1e-9
    extent = float(np.ptp(rest, axis=0).max())
    pose_bone.rotation_quaternion = Quaternion()
    bpy.context.view_layer.update()
    return {"bone": name, "vertices_in_subtree": int(inside.sum()),
            "vertices_outside": int(outside.sum()),
            "rigid_error": float(np.abs(posed[inside] - expected[inside]).max()) / extent,
            "still_error": float(np.abs(posed[outside] - rest[outside]).max()) / extent,
            "largest_move": float(np.linalg.norm(posed - rest, axis=1).max()) / extent}


def worker_check(subject):
    """The interface's path (``invoke``: forcerig in a worker thread while Blender stays
    responsive; a modal timer polls it), without the window it needs: the add-on's
    :class:`RigJob` run on a copy of the mesh, its progress read as the timer reads it, its
    result built into an armature; then a job cancelled as Esc cancels it."""
    addon = sys.modules[EXTENSION]
    copy = subject.copy()
    copy.data = subject.data.copy()
    copy.name = "threaded"
    copy.matrix_world = Matrix()
    bpy.context.scene.collection.objects.link(copy)
    make_active(copy)
    mesh = addon.read_mesh(bpy.context)
    job = addon.RigJob(mesh, {})
    job.start()
    seen = []
    while job.is_alive():
        seen.append(job.progress.percent())
        time.sleep(0.005)
    job.join()
    armature = addon.build_rig(bpy.context, mesh, job.outcome())
    out = {"names": [b.name for b in armature.data.bones], "stage": job.progress.stage,
           "percent": job.progress.percent(), "polls": len(seen),
           "never_back": seen == sorted(seen), "status": job.progress.text()}
    before = snapshot()
    cancelled = addon.RigJob(mesh, {})
    cancelled.progress.cancelled = True
    cancelled.start()
    cancelled.join()
    try:
        cancelled.outcome()
        out["cancel"] = "no error"
    except addon.RigMistake as error:
        out["cancel"] = str(error)
    out["cancel_unchanged"] = snapshot() == before
    return out


def modifier_check(subject):
    """A copy of the mesh under a Subdivision Surface modifier: the rig is of the mesh as
    Blender shows it (forcerig run here on the evaluated mesh, independently, gives the same
    bones), every vertex of the object's own mesh gets weights, the Armature modifier goes
    first (the subdivision then smooths the posed mesh)."""
    copy = subject.copy()
    copy.data = subject.data.copy()
    copy.name = "subdivided"
    copy.matrix_world = Matrix()
    bpy.context.scene.collection.objects.link(copy)
    copy.modifiers.new("Subdivision", "SUBSURF").levels = 1
    bpy.context.view_layer.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = copy.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    mesh.calc_loop_triangles()
    vertices = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", vertices)
    faces = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", faces)
    evaluated.to_mesh_clear()
    import forcerig

    expected = forcerig.rig((vertices.reshape(-1, 3), faces.reshape(-1, 3))).skeleton
    base = forcerig.rig((world_vertices(subject), np.array(
        [t.vertices[:] for t in _triangles(subject)], dtype=np.int64))).skeleton
    make_active(copy)
    result, message = call_rig()
    armature = bpy.context.view_layer.objects.active
    names = [b.name for b in armature.data.bones]
    weights = weights_of(copy, names)
    heads = bones_of(armature)["heads"]
    order = [list(expected.names).index(n) for n in names]
    return {"result": result, "message": message,
            "evaluated_vertices": len(vertices) // 3, "own_vertices": len(copy.data.vertices),
            "names_equal": sorted(names) == sorted(expected.names),
            "heads_error": float(np.abs(np.array(heads) - expected.positions[order]).max()),
            "differs_from_base": (expected.n_joints != base.n_joints or not np.allclose(
                expected.positions, base.positions, atol=1e-4)),
            "weight_sums": [float(weights.sum(axis=1).min()), float(weights.sum(axis=1).max())],
            "modifiers": [m.type for m in copy.modifiers]}


def _triangles(obj):
    obj.data.calc_loop_triangles()
    return obj.data.loop_triangles


def file_check(armature, clip_path):
    """``forcerig.animate(filepath=CLIP)``: a clip file's action, named after the clip."""
    make_active(armature)
    result, message = call_animate(filepath=clip_path)
    data = armature.animation_data
    scene = bpy.context.scene
    return {"result": result, "message": message,
            "action": data.action.name if data and data.action else None,
            "keys": sorted({len(c.keyframe_points) for c in fcurves_of(data.action)})
            if data and data.action else [],
            "frames": scene.frame_end - scene.frame_start + 1,
            "fps": scene.render.fps / scene.render.fps_base}


def main(zip_path, mesh_path, clip_path):
    for obj in list(bpy.data.objects):
        remove(obj) if obj.type in {"MESH", "CAMERA"} else bpy.data.objects.remove(obj)
    bpy.context.view_layer.update()
    report = {}

    started = time.perf_counter()
    result = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                      enable_on_install=True)
    import addon_utils

    report["install"] = {
        "result": sorted(result), "seconds": time.perf_counter() - started,
        "enabled": EXTENSION in bpy.context.preferences.addons
        and addon_utils.check(EXTENSION)[1],
        "operator": hasattr(bpy.ops.forcerig, "rig") and bpy.ops.forcerig.rig.idname(),
        "numpy": np.__version__, "numpy_path": np.__file__,
        "in_menu": any(getattr(f, "__module__", "").startswith(EXTENSION)
                       for f in bpy.types.VIEW3D_MT_object_animation._dyn_ui_initialize()),
        "panel": hasattr(bpy.types, "VIEW3D_PT_forcerig"),
        "animate_operator": hasattr(bpy.ops.forcerig, "animate")
        and bpy.ops.forcerig.animate.idname(),
        "animate_menu": hasattr(bpy.types, "FORCERIG_MT_animate"),
    }
    import numpy
    import forcerig

    report["install"]["numpy_after_forcerig"] = numpy.__version__
    report["install"]["forcerig_path"] = forcerig.__file__

    # Blender's axes are the file's: the rig compares with the command line's on the file.
    bpy.ops.wm.obj_import(filepath=mesh_path, forward_axis="Y", up_axis="Z")
    subject = bpy.context.selected_objects[0]
    report["mistakes"] = try_mistakes(subject)

    make_active(subject)
    rest_world = world_vertices(subject)
    before = snapshot()
    bpy.ops.ed.undo_push(message="before forcerig")
    started = time.perf_counter()
    result, message = call_rig()
    seconds = time.perf_counter() - started
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    rig = {"result": result, "message": message, "seconds": seconds,
           "armatures": len(armatures)}
    if armatures:
        armature = armatures[0]
        names = [b.name for b in armature.data.bones]
        weights = weights_of(subject, names)
        after = snapshot()[subject.name]
        rig.update(bones_of(armature))
        rig.update({
            "weight_sums": [float(weights.sum(axis=1).min()), float(weights.sum(axis=1).max())],
            "vertex_groups": [g.name for g in subject.vertex_groups],
            "modifiers": [(m.type, m.object.name if m.object else None)
                          for m in subject.modifiers],
            "parent": subject.parent.name if subject.parent else None,
            "armature_name": armature.name,
            "vertices_unchanged": after["vertices"] == before[subject.name]["vertices"]
            and bool(np.array_equal(world_vertices(subject), rest_world)),
            "polygons_unchanged": after["polygons"] == before[subject.name]["polygons"],
            "active": bpy.context.view_layer.objects.active.name,
        })
        report["pose"] = pose_check(subject, armature)
        subject_name, armature_name = subject.name, armature.name
        report["animate_mistakes"] = try_animate_mistakes(armature)
        make_active(armature)
        before_animate = snapshot()
        report["animate"] = animate_check(subject, armature)
        bpy.ops.ed.undo()
        armature = bpy.data.objects[armature_name]
        report["animate_undo"] = {
            "unchanged": snapshot() == before_animate,
            "actions": sorted(a.name for a in bpy.data.actions),
            "assigned": (armature.animation_data.action.name
                         if armature.animation_data and armature.animation_data.action
                         else None)}
        bpy.ops.ed.undo()
        subject = bpy.data.objects[subject_name]  # undo rebuilt every data block
        report["undo"] = {"unchanged": snapshot() == before,
                          "armatures": len(bpy.data.armatures),
                          "vertex_groups": len(subject.vertex_groups),
                          "modifiers": len(subject.modifiers)}

        moved = subject.copy()
        moved.data = subject.data.copy()
        moved.name = "moved"
        bpy.context.scene.collection.objects.link(moved)
        moved.matrix_world = Matrix.Translation((4.0, -2.0, 1.0)) @ Matrix.Scale(2.0, 4)
        make_active(moved)
        result, message = call_rig()
        moved_armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
        report["moved"] = {"result": result, "message": message,
                           **(bones_of(moved_armatures[0]) if moved_armatures else {})}
        report["names"] = names_check(moved_armatures[0])
        report["file"] = file_check(moved_armatures[0], clip_path)
        report["worker"] = worker_check(subject)
        report["modified"] = modifier_check(subject)
    report["rig"] = rig
    print("FORCERIG_ADDON " + json.dumps(report))


if __name__ == "__main__":
    arguments = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    main(*arguments)
