"""Reading compressed glTF (issue 22): a model written plain, Draco-compressed (as Blender
exports it) and ``EXT_meshopt_compression``-compressed (as gltf-transform does), each read by
``forcerig.load``; prints file sizes and the CPU time of a read (median of 5, after one warm-up)
and the installed size of the two decoders.

    PYTHONPATH=src python benchmarks/bench_compressed.py [--model ../shared/data/meshes/armadillo.obj]

Needs the ``compressed`` extra (DracoPy, meshopt); exits 0 saying so without them or the model.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
MODEL = os.path.join(HERE, "..", "..", "shared", "data", "meshes", "armadillo.obj")
sys.path.insert(0, os.path.join(HERE, "..", "tests"))


def _installed_bytes(module: str) -> int:
    spec = importlib.util.find_spec(module)
    if spec.submodule_search_locations:
        folder = list(spec.submodule_search_locations)[0]
        return sum(os.path.getsize(os.path.join(root, name))
                   for root, _, names in os.walk(folder) for name in names)
    return os.path.getsize(spec.origin)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default=MODEL)
    args = parser.parse_args(argv)
    if not os.path.isfile(args.model):
        print(f"no model at {args.model}: nothing to measure")
        return 0
    try:
        from compressed_gltf import draco_glb, meshopt_glb
        import DracoPy  # noqa: F401
        import meshopt  # noqa: F401
    except ImportError as exc:
        print(f"needs the compressed extra ({exc.name}): pip install '.[compressed]'")
        return 0
    import trimesh

    import forcerig

    mesh = trimesh.load(args.model, process=False, force="mesh")
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    folder = tempfile.mkdtemp(prefix="bench_compressed_")
    files = {"plain": os.path.join(folder, "plain.glb")}
    mesh.export(files["plain"])
    for name, data in (("draco", draco_glb(vertices, faces)),
                       ("meshopt", meshopt_glb(vertices, faces))):
        files[name] = os.path.join(folder, name + ".glb")
        with open(files[name], "wb") as handle:
            handle.write(data)
    print(f"{os.path.basename(args.model)}: {len(faces)} triangles")
    for name, path in files.items():
        forcerig.load(path)
        times = []
        for _ in range(5):
            start = time.process_time()
            forcerig.load(path)
            times.append(time.process_time() - start)
        print(f"  {name:8s} {os.path.getsize(path) / 1e6:6.2f} MB, read {np.median(times) * 1e3:6.1f} ms CPU")
    for module in ("DracoPy", "meshopt"):
        print(f"  {module} installed: {_installed_bytes(module) / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
