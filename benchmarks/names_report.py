"""How the artists' bone names of the shared rigged models read into roles.

    python benchmarks/names_report.py            # every model of ../shared/data/rigged*/
    python benchmarks/names_report.py --models   # plus one line per model

Per source pack (folder + pack or creator, from each folder's ``SOURCES.md``): how many
deforming joints got which role and which names got none; then, per humanoid and quadruped
model (the kind ``SOURCES.md`` gives), the share of the plan's 14 core roles
(:data:`forcerig.body.roles.CORE_ROLES`) found, and the plan the names read as. Only
``deforming`` joints count, re-linked to their nearest deforming ancestor, as the evaluation
reads them (:func:`forcerig.reference.read_reference`).
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import os
import re
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data"))
sys.path.insert(0, os.path.join(HERE, "..", "src"))

from forcerig.body.names import read_plan, roles_of  # noqa: E402
from forcerig.body.roles import CORE_ROLES  # noqa: E402


def sources(folder: str) -> dict:
    """Model name to (pack, kind) from the folder's ``SOURCES.md`` (``rigged``: the data
    root's). The pack is the Quaternius pack folder where the path names one, else the source
    repository; the kind is the table's third column."""
    path = os.path.join(folder, "SOURCES.md")
    if os.path.basename(folder) == "rigged":
        path = os.path.join(os.path.dirname(folder), "SOURCES.md")
    out, last = {}, None
    with open(path, encoding="utf-8") as handle:
        for line in handle:
            cells = [c.strip() for c in line.split("|")]
            if len(cells) < 8 or not cells[1].startswith("`"):
                continue
            name = cells[1].strip("`")
            kind = cells[3]
            repo = re.search(r"([\w.-]+/[\w.-]+) @ [0-9a-f]{7,40}\s*`([^`/]+)/", line)
            pack = re.search(r"Characters and Animals/([^/]+)/", line)
            if pack:
                label = "quaternius: " + " ".join(pack.group(1).replace("(two spaces)", "").split())
            elif repo and "FreeModels" in repo.group(1):
                label = "quaternius: " + repo.group(2)
            elif repo:
                label = repo.group(1)
            else:
                repo = re.search(r"([\w.-]+/[\w.-]+) @ [0-9a-f]{7,40}", line)
                label = repo.group(1) if repo else (last or name)
            last = label
            out[name] = (f"{os.path.basename(folder)}: {label}", kind)
    return out


def deforming_skeleton(path: str):
    """Names, parents (re-linked to deforming ancestors) and positions of the deforming
    joints of a ``NAME.joints.json``."""
    with open(path, encoding="utf-8") as handle:
        d = json.load(handle)
    names, parents = d["names"], np.asarray(d["parents"], dtype=np.int64)
    deforming = np.asarray(d["deforming"], dtype=bool)
    keep = np.flatnonzero(deforming)
    new = {int(j): k for k, j in enumerate(keep)}
    linked = []
    for j in keep:
        p = int(parents[j])
        while p >= 0 and not deforming[p]:
            p = int(parents[p])
        linked.append(new[p] if p >= 0 else -1)
    positions = np.asarray(d["positions"], dtype=np.float64)[keep]
    return [names[j] for j in keep], np.asarray(linked), positions


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=DATA)
    parser.add_argument("--models", action="store_true", help="one line per model")
    args = parser.parse_args(argv)
    folders = sorted(glob.glob(os.path.join(args.data, "rigged*")))
    if not folders:
        print(f"no rigged folders under {args.data}")
        return 2
    per_pack = collections.defaultdict(lambda: {"models": 0, "joints": 0, "roles": collections.Counter(),
                                                "unmapped": collections.Counter()})
    core_rows = []
    n_models = 0
    for folder in folders:
        info = sources(folder)
        for path in sorted(glob.glob(os.path.join(folder, "*.joints.json"))):
            name = os.path.basename(path)[: -len(".joints.json")]
            pack, kind = info.get(name, (os.path.basename(folder), ""))
            names, parents, positions = deforming_skeleton(path)
            plan = read_plan(names, parents, positions)
            roles = roles_of(names, parents, positions)
            n_models += 1
            entry = per_pack[pack]
            entry["models"] += 1
            entry["joints"] += len(names)
            for n, r in zip(names, roles):
                if r is None:
                    entry["unmapped"][re.sub(r"\d+", "#", n)] += 1
                else:
                    entry["roles"][re.sub(r"\.[LR]$", ".S", r)] += 1
            truth = "humanoid" if "humanoid" in kind else "quadruped" if "quadruped" in kind else None
            if truth:
                found = set(roles) & set(CORE_ROLES[truth])
                core_rows.append((name, pack, truth, plan, len(found) / 14, sorted(set(CORE_ROLES[truth]) - found)))
            if args.models:
                mapped = sum(r is not None for r in roles)
                print(f"{name:34s} {plan:11s} {mapped:3d}/{len(names):3d} roles  [{kind}]")
    print(f"\n{n_models} models\n")
    for pack in sorted(per_pack):
        e = per_pack[pack]
        mapped = sum(e["roles"].values())
        print(f"## {pack}: {e['models']} models, {e['joints']} deforming joints, "
              f"{mapped} with a role ({mapped / max(e['joints'], 1):.0%})")
        print("   roles: " + ", ".join(f"{r} {c}" for r, c in sorted(e["roles"].items())))
        if e["unmapped"]:
            print("   no role: " + ", ".join(f"{n} {c}" for n, c in sorted(e["unmapped"].items())))
    for truth in ("humanoid", "quadruped"):
        rows = [r for r in core_rows if r[2] == truth]
        if not rows:
            continue
        shares = np.array([r[4] for r in rows])
        right = sum(r[3] == truth for r in rows)
        print(f"\n# {truth}s ({len(rows)} by SOURCES.md): core roles found, mean {shares.mean():.0%}, "
              f"median {np.median(shares):.0%}; {sum(shares == 1)} complete; plan read as "
              f"{truth} on {right}")
        for name, pack, _, plan, share, missing in rows:
            print(f"   {name:34s} {share:5.0%}  plan {plan:10s} missing: {' '.join(missing) or '-'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
