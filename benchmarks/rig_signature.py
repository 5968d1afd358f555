"""Rig signatures: one sha256 per model over what a rig is, to show that a refactoring changed none.

A model's signature hashes the bytes of the skeleton's positions, parents and joint names and of
the binding's joints and weights, rigged with the default options. The same signatures before and
after a change mean the change moved code without changing a single rig, bit for bit.

The nine models of the check (the meshes of ``meshes/`` and artists' models of ``rigged*/``) are
rigged by default; ``--all`` rigs the 62 artist-rigged models of ``rigged/``, ``rigged_cc0/`` and
``rigged_more/`` (their bind-pose meshes) instead.

Usage::

    python benchmarks/rig_signature.py [--all] [--data DIR] [--without-names] [--body PLAN]
                                       [--save FILE | --check FILE]

``--without-names`` leaves the joint names out of the hash: a change that only renames bones
(the body stage's names for generic rigs) keeps those signatures. ``--body PLAN`` rigs with
``body=PLAN``: ``--body generic --without-names`` keeps the curve skeleton of stages 1-13 and
its binding, bit for bit, so it compares with a tree from before the body stage (stages 14-16),
which changes rigs by design (there, leave ``--body`` out: that tree has no such option).

``--save FILE`` writes the signatures as JSON; ``--check FILE`` compares with a saved file and
exits 1 when any model differs (or is missing). Without ``../shared/data`` (or ``--data``) it
says so and exits 0: there is nothing to check.
"""

from __future__ import annotations

import argparse
import glob
import hashlib
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_DATA = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data"))

#: The nine models of the check: (name, path under the data folder).
NINE = (
    ("ant", "meshes/ant.ply"),
    ("nut", "meshes/nut.ply"),
    ("horse", "meshes/horse.ply"),
    ("armadillo", "meshes/armadillo.obj"),
    ("spot", "meshes/spot.obj"),
    ("octopus_low", "meshes/octopus_low.obj"),
    ("dwarf", "rigged/dwarf.bind.obj"),
    ("quaternius_skeleton", "rigged_cc0/quaternius_skeleton.bind.obj"),
    ("quaternius_bat", "rigged/quaternius_bat.bind.obj"),
)

#: The folders of artist-rigged models ``--all`` rigs.
RIGGED_FOLDERS = ("rigged", "rigged_cc0", "rigged_more")


def models(data: str, everything: bool) -> list:
    """The (name, path) pairs to rig: the nine, or every ``*.bind.obj`` of the rigged folders."""
    if not everything:
        return [(name, os.path.join(data, path)) for name, path in NINE]
    out = []
    for folder in RIGGED_FOLDERS:
        for path in sorted(glob.glob(os.path.join(data, folder, "*.bind.obj"))):
            out.append((f"{folder}/{os.path.basename(path)[:-len('.bind.obj')]}", path))
    return out


def signature(rig, names: bool = True) -> str:
    """The sha256 of a rig's positions, parents, names (unless ``names`` is False), binding
    joints and weights."""
    digest = hashlib.sha256()
    skeleton, binding = rig.skeleton, rig.binding
    for array in (skeleton.positions, skeleton.parents, binding.joints, binding.weights):
        digest.update(str(array.dtype).encode())
        digest.update(repr(array.shape).encode())
        digest.update(array.tobytes())
    if names:
        digest.update("\0".join(skeleton.names).encode())
    return digest.hexdigest()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--all", action="store_true", help="the 62 artist-rigged models")
    parser.add_argument("--data", default=DEFAULT_DATA, help="the shared data folder")
    parser.add_argument("--without-names", action="store_true",
                        help="hash positions, parents and binding only")
    parser.add_argument("--body", metavar="PLAN",
                        help="rig with body=PLAN (e.g. generic: the curve skeleton, unplaced)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--save", metavar="FILE", help="write the signatures to FILE (JSON)")
    group.add_argument("--check", metavar="FILE", help="compare with the signatures in FILE")
    args = parser.parse_args(argv)
    if not os.path.isdir(args.data):
        print(f"no shared data at {args.data}: nothing to sign")
        return 0

    import forcerig

    options = {} if args.body is None else {"body": args.body}
    signatures = {}
    for name, path in models(args.data, args.all):
        if not os.path.exists(path):
            print(f"{name}: missing ({path})")
            continue
        start = time.perf_counter()
        signatures[name] = signature(forcerig.rig(path, **options), names=not args.without_names)
        print(f"{name:40s} {signatures[name]}  {time.perf_counter() - start:6.1f} s", flush=True)

    if args.save:
        with open(args.save, "w") as f:
            json.dump(signatures, f, indent=1, sort_keys=True)
        print(f"wrote {len(signatures)} signatures to {args.save}")
    if args.check:
        with open(args.check) as f:
            expected = json.load(f)
        differ = sorted(n for n in expected.keys() | signatures.keys()
                        if expected.get(n) != signatures.get(n))
        if differ:
            print(f"{len(differ)} of {len(expected)} differ: {', '.join(differ)}")
            return 1
        print(f"all {len(expected)} signatures identical")
    return 0


if __name__ == "__main__":
    sys.exit(main())
