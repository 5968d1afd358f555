"""Reading glTF binaries: forcerig's one GLB reader against pygltflib's.

For every ``.glb`` of ``../shared/data/rigged*`` (the artists' rigs), the time to get the JSON
document and the binary chunk: :func:`forcerig.export.gltf.parse_glb` (``struct`` and the
standard ``json`` module) against ``pygltflib.GLTF2.load_from_bytes`` (its dataclass decoding),
best of ``--repeat`` rounds; and the time :func:`forcerig.evaluate.read_reference_glb` takes per
file, the whole artist-rig reader that parse_glb serves. The files are read into memory first.

Run: ``python benchmarks/bench_glb_read.py [--repeat 3]`` from the repository root.
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "..", "shared", "data")


def _best(function, datas, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        for data in datas:
            function(data)
        best = min(best, time.perf_counter() - start)
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    paths = sorted(glob.glob(os.path.join(DATA, "rigged*", "*.glb")))
    if not paths:
        print(f"no .glb files under {os.path.relpath(DATA)}; nothing to measure")
        return 0
    import pygltflib

    from forcerig.evaluate import read_reference_glb
    from forcerig.export.gltf import parse_glb

    datas = []
    for path in paths:
        with open(path, "rb") as handle:
            datas.append(handle.read())
    megabytes = sum(map(len, datas)) / 1e6
    print(f"{len(datas)} files, {megabytes:.1f} MB, best of {args.repeat} rounds")
    ours = _best(lambda d: parse_glb(d, "glb"), datas, args.repeat)
    theirs = _best(pygltflib.GLTF2.load_from_bytes, datas, args.repeat)
    print("| reader | s for all | ms a file |")
    print("|---|---:|---:|")
    print(f"| forcerig parse_glb | {ours:.3f} | {1000 * ours / len(datas):.1f} |")
    print(f"| pygltflib GLTF2.load_from_bytes | {theirs:.3f} | {1000 * theirs / len(datas):.1f} |")
    start = time.perf_counter()
    for path in paths:
        read_reference_glb(path)
    whole = time.perf_counter() - start
    print(f"| read_reference_glb (whole rig, once) | {whole:.3f} | {1000 * whole / len(datas):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
