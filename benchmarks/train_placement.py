"""Rebuild the placement model shipped in ``src/forcerig/data/placement.json``.

    python benchmarks/train_placement.py            # train on the 62 rigs, write the file
    python benchmarks/train_placement.py --check    # train twice, compare the bytes, write nothing

Trains :func:`forcerig.skeleton.placement.train_placement` on every artist rig of ``../shared/data/rigged``,
``rigged_cc0`` and ``rigged_more`` at the default options, with seed 0. The result depends
only on the data, the options and the scikit-learn version (recorded in the file), so the same
run gives the same bytes; ``--check`` shows it. Quality is measured under grouped
cross-validation by ``benchmarks/crossval.py``, never on this model.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data"))
TARGET = os.path.normpath(os.path.join(HERE, "..", "src", "forcerig", "data", "placement.json"))
FOLDERS = ("rigged", "rigged_cc0", "rigged_more")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default=DATA)
    parser.add_argument("-o", "--output", default=TARGET)
    parser.add_argument("--check", action="store_true",
                        help="train twice and compare the bytes; write nothing")
    args = parser.parse_args(argv)
    from forcerig.skeleton.placement import train_placement

    folders = [os.path.join(args.data, f) for f in FOLDERS
               if os.path.isdir(os.path.join(args.data, f))]
    if not folders:
        print(f"no rigged data under {args.data}", file=sys.stderr)
        return 1
    texts = []
    for _ in range(2 if args.check else 1):
        clock = time.perf_counter()
        placement = train_placement(folders, seed=0)
        text = placement.to_json()
        texts.append(text)
        print(f"trained on {len(placement.meta['models'])} models, {placement.meta['n_chains']} "
              f"chains, {placement.meta['n_points']} points in "
              f"{time.perf_counter() - clock:.1f}s; {len(text.encode())} bytes, sha256 "
              f"{hashlib.sha256(text.encode()).hexdigest()[:16]}")
    if args.check:
        same = texts[0] == texts[1]
        print("identical" if same else "DIFFERENT")
        if os.path.exists(args.output):
            with open(args.output, encoding="utf-8") as handle:
                print("matches the shipped file" if handle.read() == texts[0]
                      else "differs from the shipped file")
        return 0 if same else 1
    placement.save(args.output)
    print(f"wrote {os.path.relpath(args.output)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
