"""Import an FBX in Blender (the ``bpy`` module) and report what Blender sees.

Run with the Blender venv's Python::

    .venv-blender/bin/python tests/fbx_probe.py RIG.fbx

Prints one line ``FORCERIG_PROBE {json}`` with: the number of armatures and meshes; bone names
and their parents; the actions and how many keyframes they hold; for each skinned mesh vertex,
its rest position (world, converted to glTF's Y-up frame so that it compares with forcerig's
input) and its vertex-group weights.
"""

import json
import sys

import bpy
from mathutils import Matrix, Vector

BLENDER_TO_GLTF = Matrix(((1, 0, 0, 0), (0, 0, -1, 0), (0, 1, 0, 0), (0, 0, 0, 1))).inverted()


def main(path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.fbx(filepath=path)
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    meshes = [o for o in bpy.data.objects
              if o.type == "MESH" and any(m.type == "ARMATURE" for m in o.modifiers)]
    report = {
        "armatures": len(armatures),
        "meshes": len(meshes),
        "objects": sorted(o.type for o in bpy.data.objects),
        "bones": {},
        "actions": {a.name: sum(len(c.keyframe_points) for c in _fcurves(a))
                    for a in bpy.data.actions},
        "rest": [],
        "weights": [],
    }
    if armatures:
        report["bones"] = {b.name: (b.parent.name if b.parent else None)
                           for b in armatures[0].data.bones}
    for mesh_object in meshes:
        groups = [g.name for g in mesh_object.vertex_groups]
        world = BLENDER_TO_GLTF @ mesh_object.matrix_world
        for vertex in mesh_object.data.vertices:
            p = world @ Vector((vertex.co[0], vertex.co[1], vertex.co[2], 1.0))
            report["rest"].append([p[0], p[1], p[2]])
            report["weights"].append({groups[g.group]: g.weight for g in vertex.groups})
    print("FORCERIG_PROBE " + json.dumps(report))


def _fcurves(action):
    # Blender 5 keeps f-curves in layered actions (layers > strips > channel bags).
    if hasattr(action, "fcurves"):
        return list(action.fcurves)
    curves = []
    for layer in action.layers:
        for strip in layer.strips:
            for bag in strip.channelbags:
                curves.extend(bag.fcurves)
    return curves


if __name__ == "__main__":
    main(sys.argv[1])
