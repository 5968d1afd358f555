"""FBX to glTF binary, run inside Blender (not imported by forcerig itself): how forcerig reads
an FBX motion clip.

Run by :func:`forcerig.export.fbx.fbx_to_gltf` as one of::

    PYTHON_WITH_BPY blender_clip.py IN.fbx OUT.glb
    blender --background --factory-startup --python blender_clip.py -- IN.fbx OUT.glb

Imports the FBX (armature, meshes if any, its takes as actions) and exports a glTF binary with
every action as an animation (``export_animation_mode='ACTIONS'``), the skin and its inverse
bind matrices. Prints ``FORCERIG_CLIP {json}`` (bones, actions); a failure exits non-zero
with ``FORCERIG_CLIP_ERROR message`` on stderr.
"""

import json
import sys


def _arguments(argv):
    argv = argv[argv.index("--") + 1:] if "--" in argv else argv[1:]
    if len(argv) != 2:
        sys.stderr.write("usage: blender_clip.py IN.fbx OUT.glb\n")
        sys.exit(2)
    return argv


def main(argv):
    source, target = _arguments(argv)
    import bpy  # optional dependency: there only inside Blender

    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = bpy.ops.import_scene.fbx(filepath=source)
    if "FINISHED" not in result:
        raise RuntimeError("Blender's FBX importer could not read it")
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    if not armatures:
        raise RuntimeError("it holds no armature (a clip needs a skeleton)")
    if not bpy.data.actions:
        raise RuntimeError("it holds no animation")
    result = bpy.ops.export_scene.gltf(filepath=target, export_format="GLB",
                                       export_animations=True,
                                       export_animation_mode="ACTIONS",
                                       export_skins=True, export_yup=True)
    if "FINISHED" not in result:
        raise RuntimeError("Blender's glTF exporter failed")
    print("FORCERIG_CLIP " + json.dumps({"bones": [b.name for b in armatures[0].data.bones],
                                         "actions": sorted(a.name for a in bpy.data.actions)}))


if __name__ == "__main__":
    try:
        main(sys.argv)
    except Exception as error:  # one line for forcerig to quote, and a failing status
        sys.stderr.write(f"FORCERIG_CLIP_ERROR {type(error).__name__}: {error}\n")
        sys.stdout.flush()
        sys.stderr.flush()
        sys.exit(1)
