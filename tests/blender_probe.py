"""Import a forcerig .glb in Blender (the ``bpy`` module) and report what Blender sees.

Run with the Blender venv's Python (not forcerig's: bpy pins its own numpy)::

    .venv-blender/bin/python tests/blender_probe.py RIG.glb BONE AX AY AZ DEGREES

Prints one line ``FORCERIG_PROBE {json}`` with: the number of armatures; bone names and their
parents; for the skinned mesh, each vertex's rest position and its vertex-group weights; and
each bone's rest axes; the vertex positions after rotating bone ``BONE`` by ``DEGREES`` about the axis ``(AX, AY, AZ)``
through the bone's head. Positions and the axis are in glTF's frame (Y up), converted from and
to Blender's (Z up), so they compare directly with forcerig's own ``pose``.
"""

import json
import math
import sys

import bpy
from mathutils import Matrix, Vector

# glTF (x, y, z) is Blender (x, -z, y).
GLTF_TO_BLENDER = Matrix(((1, 0, 0, 0), (0, 0, -1, 0), (0, 1, 0, 0), (0, 0, 0, 1)))
BLENDER_TO_GLTF = GLTF_TO_BLENDER.inverted()


def _to_gltf(v):
    p = BLENDER_TO_GLTF @ Vector((v[0], v[1], v[2], 1.0))
    return [p[0], p[1], p[2]]


def _evaluated_positions(mesh_object):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = mesh_object.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    world = evaluated.matrix_world
    out = [_to_gltf(world @ v.co) for v in mesh.vertices]
    evaluated.to_mesh_clear()
    return out


def main(argv):
    path, bone_name = argv[0], argv[1]
    axis = Vector([float(a) for a in argv[2:5]])
    degrees = float(argv[5])

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    # Skinned meshes only: the importer also adds a bone-display shape (an Icosphere in a
    # "glTF_not_exported" collection) that is not part of the file.
    meshes = [
        o
        for o in bpy.data.objects
        if o.type == "MESH" and any(m.type == "ARMATURE" for m in o.modifiers)
    ]
    report = {
        "armatures": len(armatures),
        "meshes": len(meshes),
        "bones": [],
        "bone_parents": {},
        "vertex_groups": [],
        "rest": [],
        "weights": [],
        "posed": [],
    }
    if len(armatures) != 1 or len(meshes) != 1:
        print("FORCERIG_PROBE " + json.dumps(report))
        return
    armature, mesh_object = armatures[0], meshes[0]
    # The importer plays our demo animation; report it, then drop it so the pose is ours.
    report["actions"] = sorted(a.name for a in bpy.data.actions)
    report["frame_range"] = [bpy.context.scene.frame_start, bpy.context.scene.frame_end]
    if armature.animation_data is not None:
        armature.animation_data_clear()
    for pose_bone in armature.pose.bones:
        pose_bone.matrix_basis = Matrix.Identity(4)
    bpy.context.view_layer.update()
    report["bones"] = [b.name for b in armature.data.bones]
    # Each bone's rest axes (columns X, Y, Z) in glTF's frame: Blender's bones point down Y.
    report["bone_axes"] = {}
    for b in armature.data.bones:
        rotation = (BLENDER_TO_GLTF @ armature.matrix_world @ b.matrix_local).to_3x3()
        report["bone_axes"][b.name] = [list(row) for row in rotation]
    report["bone_parents"] = {
        b.name: (b.parent.name if b.parent else None) for b in armature.data.bones
    }
    report["armature_modifiers"] = [
        m.object.name for m in mesh_object.modifiers if m.type == "ARMATURE" and m.object
    ]
    groups = [g.name for g in mesh_object.vertex_groups]
    report["vertex_groups"] = groups
    report["rest"] = _evaluated_positions(mesh_object)
    report["weights"] = [
        {groups[g.group]: g.weight for g in v.groups if g.weight > 0}
        for v in mesh_object.data.vertices
    ]

    # Rotate the bone about its head by the given world rotation (glTF frame): set its
    # armature-space pose matrix so that its deformation is A^-1 W A, W the world rotation.
    pose_bone = armature.pose.bones[bone_name]
    head_world = armature.matrix_world @ pose_bone.bone.head_local
    rotation = (
        GLTF_TO_BLENDER @ Matrix.Rotation(math.radians(degrees), 4, axis.normalized()) @ BLENDER_TO_GLTF
    )
    world = Matrix.Translation(head_world) @ rotation @ Matrix.Translation(-head_world)
    to_armature = armature.matrix_world.inverted()
    pose_bone.matrix = to_armature @ world @ armature.matrix_world @ pose_bone.bone.matrix_local
    bpy.context.view_layer.update()
    report["bone_head"] = _to_gltf(head_world)
    report["posed"] = _evaluated_positions(mesh_object)
    print("FORCERIG_PROBE " + json.dumps(report))


if __name__ == "__main__":
    main(sys.argv[1:])
