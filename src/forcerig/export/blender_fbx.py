"""glTF binary to FBX binary, run inside Blender (not imported by forcerig itself).

Run by :func:`forcerig.export.fbx.write_fbx` as one of::

    PYTHON_WITH_BPY blender_fbx.py IN.glb OUT.fbx
    blender --background --factory-startup --python blender_fbx.py -- IN.glb OUT.fbx

It imports the glTF (our armature, skinned mesh and demo animation), keeps the armature and the
meshes it deforms (the importer also adds a bone-display shape that is not part of the file),
and exports them as binary FBX with the vertex groups and the baked animation, without leaf
bones. Object ids and the header's time are made stable so that the same rig gives the same bytes.
On success it prints one line ``FORCERIG_FBX {json}`` (bones, meshes, actions); any failure
exits with a non-zero status and a message on stderr.
"""

import datetime
import hashlib
import json
import sys


def _arguments(argv):
    if "--" in argv:
        argv = argv[argv.index("--") + 1:]
    else:
        argv = argv[1:]
    if len(argv) != 2:
        sys.stderr.write("usage: blender_fbx.py IN.glb OUT.fbx\n")
        sys.exit(2)
    return argv


def _stable_hash(key):
    digest = hashlib.sha256(repr(key).encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "little", signed=True)


def _make_deterministic():
    # Blender's FBX exporter derives object ids from hash() of names (salted per process) and
    # stamps the header with datetime.now(): a stable hash and a fixed time give the same bytes
    # for the same rig. The exporter reads hash as a module global, so shadowing it suffices.
    from io_scene_fbx import export_fbx_bin, fbx_utils  # optional dependency: in Blender

    fbx_utils.hash = _stable_hash

    original = export_fbx_bin.fbx_header_elements
    fixed = datetime.datetime(2000, 1, 1)

    def header_elements(root, scene_data, time=None):
        return original(root, scene_data, fixed)

    export_fbx_bin.fbx_header_elements = header_elements


def main(argv):
    source, target = _arguments(argv)
    import bpy  # optional dependency: runs inside Blender

    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = bpy.ops.import_scene.gltf(filepath=source)
    if "FINISHED" not in result:
        raise RuntimeError(f"Blender could not import {source!r}")
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    if len(armatures) != 1:
        raise RuntimeError(f"expected one armature in {source!r}, Blender found {len(armatures)}")
    armature = armatures[0]
    meshes = [o for o in bpy.data.objects if o.type == "MESH"
              and any(m.type == "ARMATURE" and m.object == armature for m in o.modifiers)]
    if not meshes:
        raise RuntimeError(f"no mesh skinned to the armature in {source!r}")
    for obj in bpy.data.objects:
        obj.hide_set(False)
        obj.select_set(obj == armature or obj in meshes)
    bpy.context.view_layer.objects.active = armature
    actions = sorted(a.name for a in bpy.data.actions)

    _make_deterministic()
    result = bpy.ops.export_scene.fbx(
        filepath=target,
        use_selection=True,
        object_types={"ARMATURE", "MESH"},
        add_leaf_bones=False,
        bake_anim=True,
        bake_anim_use_all_actions=True,
        bake_anim_use_nla_strips=False,
        use_armature_deform_only=False,
        path_mode="COPY",
        embed_textures=True,
    )
    if "FINISHED" not in result:
        raise RuntimeError(f"Blender could not export {target!r}")
    report = {
        "bones": [b.name for b in armature.data.bones],
        "meshes": len(meshes),
        "actions": actions,
        "blender": bpy.app.version_string,
    }
    print("FORCERIG_FBX " + json.dumps(report))


if __name__ == "__main__":
    try:
        main(sys.argv)
    except Exception as error:  # one line for forcerig to quote, and a failing status
        sys.stderr.write(f"FORCERIG_FBX_ERROR {type(error).__name__}: {error}\n")
        sys.stdout.flush()
        sys.stderr.flush()
        sys.exit(1)
