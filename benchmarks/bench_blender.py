"""The Blender extension's first click: seconds of "Rig selected mesh" in fresh Blender
processes (the ``bpy`` module of ``.venv-blender``, background mode), and of "Animate" with
a shipped clip on the rig.

    python benchmarks/bench_blender.py [--zip dist/forcerig_blender-VERSION.zip]
                                       [--mesh ../shared/data/meshes/homer.obj] [--clip walk]

Without ``--zip`` the zip is built first (``tools/build_blender_addon.py``, wheels kept in
``build/blender-wheels``). Two Blender processes share a new, empty ``BLENDER_USER_RESOURCES``
(and ``XDG_CACHE_HOME``; ``NUMBA_CACHE_DIR`` unset, so numba caches inside the extension's
own site-packages, as it does for a user):

1. a fresh install: ``package_install_files`` (timed), the mesh imported, the first click
   (every kernel compiles: nothing is cached yet) and a second click in the same process;
2. the next Blender session: the extension enabled again (its wheels stay installed), the
   first click of that session (the kernels load from numba's cache).

Prints wall and CPU seconds (the CPU figure is the one to read on a busy machine). Skips
(exit 0) without ``.venv-blender`` or the mesh.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BLENDER_PYTHON = os.path.join(ROOT, ".venv-blender", "bin", "python")
DEFAULT_MESH = os.path.join(ROOT, "..", "shared", "data", "meshes", "homer.obj")

#: Run inside Blender: argv = ZIP MESH MODE ("install" or "session").
INSIDE = r'''
import json, sys, time
import bpy
zip_path, mesh_path, mode, clip = sys.argv[sys.argv.index("--") + 1:]
for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj)
out = {}
started, cpu = time.perf_counter(), time.process_time()
if mode == "install":
    bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                             enable_on_install=True)
    out["install"] = time.perf_counter() - started
else:
    import addon_utils
    addon_utils.enable("bl_ext.user_default.forcerig_blender", default_set=True)
    out["enable"] = time.perf_counter() - started
out["start_cpu"] = time.process_time() - cpu
bpy.ops.wm.obj_import(filepath=mesh_path, forward_axis="Y", up_axis="Z")
mesh = bpy.context.selected_objects[0]
for click in ("first_click", "second_click"):
    for other in list(bpy.data.objects):
        if other.type == "ARMATURE":
            bpy.data.objects.remove(other)
    for group in list(mesh.vertex_groups):
        mesh.vertex_groups.remove(group)
    for modifier in list(mesh.modifiers):
        mesh.modifiers.remove(modifier)
    mesh.parent = None
    bpy.context.view_layer.objects.active = mesh
    mesh.select_set(True)
    started, cpu = time.perf_counter(), time.process_time()
    result = bpy.ops.forcerig.rig()
    out[click] = time.perf_counter() - started
    out[click + "_cpu"] = time.process_time() - cpu
    out["bones"] = len([o for o in bpy.data.objects if o.type == "ARMATURE"][0].data.bones)
armature = bpy.context.view_layer.objects.active
for animate in ("first_animate", "second_animate"):
    for action in list(bpy.data.actions):
        bpy.data.actions.remove(action)
    started, cpu = time.perf_counter(), time.process_time()
    bpy.ops.forcerig.animate(clip=clip)
    out[animate] = time.perf_counter() - started
    out[animate + "_cpu"] = time.process_time() - cpu
    out["frames"] = bpy.context.scene.frame_end - bpy.context.scene.frame_start + 1
    out["action"] = armature.animation_data.action.name
print("FORCERIG_BENCH " + json.dumps(out))
'''


def run_blender(script: str, arguments: list[str], env: dict) -> dict:
    done = subprocess.run([BLENDER_PYTHON, script, "--", *arguments], capture_output=True,
                          text=True, env=env, timeout=3600)
    lines = [line for line in done.stdout.splitlines() if line.startswith("FORCERIG_BENCH ")]
    if done.returncode or len(lines) != 1:
        raise SystemExit(f"Blender run failed (exit {done.returncode}):\n"
                         f"{done.stdout[-2000:]}\n{done.stderr[-2000:]}")
    return json.loads(lines[0].split(" ", 1)[1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--zip", default=None, help="the extension zip (default: build it)")
    parser.add_argument("--mesh", default=DEFAULT_MESH, help="the mesh to rig (an OBJ)")
    parser.add_argument("--clip", default="walk", help="the shipped clip to animate it with")
    args = parser.parse_args(argv)
    if not os.path.exists(BLENDER_PYTHON):
        print("skipped: no .venv-blender (see the Makefile)")
        return 0
    if not os.path.exists(args.mesh):
        print(f"skipped: no {os.path.relpath(args.mesh)}")
        return 0
    with tempfile.TemporaryDirectory(prefix="forcerig-bench-blender-") as folder:
        zip_path = args.zip
        if zip_path is None:
            sys.path.insert(0, os.path.join(ROOT, "tools"))
            import build_blender_addon  # tools/ is not a package

            zip_path = build_blender_addon.build(
                os.path.join(folder, "dist"), BLENDER_PYTHON,
                os.path.join(ROOT, "build", "blender-wheels"))
        script = os.path.join(folder, "inside.py")
        with open(script, "w") as handle:
            handle.write(INSIDE)
        env = {k: v for k, v in os.environ.items()
               if k not in {"NUMBA_CACHE_DIR", "PYTHONPATH"}}
        env.update(BLENDER_USER_RESOURCES=os.path.join(folder, "blender-user"),
                   XDG_CACHE_HOME=os.path.join(folder, "cache"))
        mesh = os.path.abspath(args.mesh)
        fresh = run_blender(script, [os.path.abspath(zip_path), mesh, "install", args.clip], env)
        session = run_blender(script, [os.path.abspath(zip_path), mesh, "session", args.clip], env)
    name = os.path.basename(args.mesh)
    print(f"mesh: {name} ({fresh['bones']} bones); wall seconds (CPU seconds of the Blender "
          f"process, all its threads); load average {os.getloadavg()[0]:.1f}")
    print(f"fresh install: install {fresh['install']:.2f} s ({fresh['start_cpu']:.2f}), "
          f"first click {fresh['first_click']:.2f} s ({fresh['first_click_cpu']:.2f}; "
          f"kernels compile), second click {fresh['second_click']:.2f} s "
          f"({fresh['second_click_cpu']:.2f})")
    print(f"next session:  enable {session['enable']:.2f} s ({session['start_cpu']:.2f}), "
          f"first click {session['first_click']:.2f} s ({session['first_click_cpu']:.2f}), "
          f"second click {session['second_click']:.2f} s ({session['second_click_cpu']:.2f})")
    for label, run in (("fresh install", fresh), ("next session", session)):
        print(f"{label}: animate {args.clip} ({run['frames']} frames) first "
              f"{run['first_animate']:.2f} s ({run['first_animate_cpu']:.2f}), second "
              f"{run['second_animate']:.2f} s ({run['second_animate_cpu']:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
