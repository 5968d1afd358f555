"""Body plan and orientation accuracy over every model of ``../shared/data`` (issue 19).

    python benchmarks/body_report.py              # the tables
    python benchmarks/body_report.py --models     # plus one line per model

Each model (the 93 artist-rigged ones of ``rigged*/`` and the meshes of ``meshes/``) is rigged
once up to its finished curve skeleton at the default options; the skeleton, the force field
(without its refined pieces) and the artist's deforming joints are cached in
``out/body_cache/`` (one pickle per model, rebuilt when missing).
:func:`forcerig.body.plan.find_body` then runs on the cache.

Ground truth:

* plan: ``benchmarks/body_plans.json`` (read from each ``SOURCES.md``'s kind);
* up and front of the rigged models, from the artist's deforming skeleton, its joints' roles
  read from their names (:func:`forcerig.body.names.roles_of`): up from the feet to the hips
  when the names give both, else the glTF file's +Y; the character's left
  from its ``.R`` joints to its ``.L`` ones, front = left x up; without sides, from the hips to
  the head across up; models whose names give neither have no front truth (counted apart).
  Right means our signed axis is the artist's.

Cross-validation: the plan rules' thresholds (:data:`forcerig.body.plan.PLAN_RULES`) are
chosen on a grid by leave-one-pack-out: for each source pack, the setting of best accuracy
on the other packs' rigged models scores that pack's models (ties go to the shipped
setting, then to grid order). Printed beside it: the shipped setting on every model (chosen
by hand looking at these models, so not a held-out figure). Orientation has no fitted
threshold.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import itertools
import json
import os
import pickle
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data"))
CACHE = os.path.normpath(os.path.join(HERE, "..", "out", "body_cache"))
#: 3: the curve skeleton of stages 1-13 (2 held the body stage's placed one).
CACHE_VERSION = 3
PLANS_FILE = os.path.join(HERE, "body_plans.json")
sys.path.insert(0, os.path.join(HERE, "..", "src"))

#: The thresholds' grid of the cross-validation.
GRID = {"long": (0.25, 0.3, 0.35), "many": (6, 7, 8), "wing": (0.6, 0.7, 0.8),
        "spread": (0.15, 0.2, 0.3), "low": (0.33, 0.38, 0.45), "elongation": (1.8, 2.0, 2.5),
        "spine": (1.3, 1.5, 1.8)}
#: Rules the census depends on (the rest only the classification).
CENSUS_KEYS = ("long", "wing")


def ground_truth() -> dict:
    with open(PLANS_FILE, encoding="utf-8") as handle:
        return json.load(handle)["models"]


def mesh_path(data: str, key: str) -> str | None:
    folder, name = key.split("/", 1)
    directory = os.path.join(data, folder)
    if folder == "meshes":
        for entry in sorted(os.listdir(directory)):
            if os.path.splitext(entry)[0] == name:
                return os.path.join(directory, entry)
        return None
    path = os.path.join(directory, name + ".bind.obj")
    return path if os.path.exists(path) else None


def cached(data: str, key: str) -> dict:
    """Skeleton, field and artist joints of one model, from the cache or computed."""
    os.makedirs(CACHE, exist_ok=True)
    path = os.path.join(CACHE, key.replace("/", "__") + ".pkl")
    if os.path.exists(path):
        with open(path, "rb") as handle:
            entry = pickle.load(handle)
        if entry.get("version") == CACHE_VERSION:
            return entry
    from forcerig.io.model import load
    from body_data import rules_rig

    source = mesh_path(data, key)
    model = load(source)
    t0 = time.perf_counter()
    made_field, made_skeleton = rules_rig(model)
    # The field without its refined pieces (the body stage reads the base grid only), its
    # model without the textures (which do not pickle).
    field = dataclasses.replace(made_field, refined=(),
                                model=dataclasses.replace(made_field.model, visual=None))
    entry = {"version": CACHE_VERSION, "source": os.path.relpath(source, data),
             "skeleton": made_skeleton, "field": field,
             "seconds": time.perf_counter() - t0, "reference": None}
    folder, name = key.split("/", 1)
    if folder != "meshes":
        from forcerig.io.reference import read_reference

        reference = read_reference(os.path.join(data, folder), name, allow_unweighted=True)
        entry["reference"] = reference.skeleton
    tmp = path + ".tmp"
    with open(tmp, "wb") as handle:
        pickle.dump(entry, handle, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)
    return entry


def artist_frame(reference) -> tuple[str | None, str | None, str]:
    """The artist's up and front as signed axes (None when the names do not say) and how
    they were read."""
    from forcerig.body.names import roles_of
    from forcerig.body.orient import nearest_axis
    from forcerig.body.roles import side_of

    pos = np.asarray(reference.positions, dtype=np.float64)
    roles = roles_of(reference.names, reference.parents, pos)
    where = {r: i for i, r in enumerate(roles) if r is not None}
    feet = [where[r] for r in where if r.startswith(("foot", "front_foot", "back_foot"))]
    how = []
    if "hips" in where and feet:
        # The hips stand above the feet on two legs and on four (the head may lie ahead).
        up_v = pos[where["hips"]] - pos[feet].mean(axis=0)
        how.append("up: names")
    else:
        up_v = np.array([0.0, 1.0, 0.0])
        how.append("up: file")
    up_axis = nearest_axis(up_v)
    up_v = np.zeros(3)
    up_v["XYZ".index(up_axis[1])] = 1.0 if up_axis[0] == "+" else -1.0
    left = [i for i, r in enumerate(roles) if side_of(r) == "L"]
    right = [i for i, r in enumerate(roles) if side_of(r) == "R"]
    front = None
    if left and right:
        side = pos[left].mean(axis=0) - pos[right].mean(axis=0)
        side -= (side @ up_v) * up_v
        if np.linalg.norm(side) > 0:
            front = nearest_axis(np.cross(side, up_v))
            how.append("front: sides")
    elif "head" in where and "hips" in where:
        ahead = pos[where["head"]] - pos[where["hips"]]
        ahead -= (ahead @ up_v) * up_v
        if np.linalg.norm(ahead) > 0:
            front = nearest_axis(ahead)
            how.append("front: hips to head")
    return up_axis, front, ", ".join(how)


def settings():
    keys = list(GRID)
    return [dict(zip(keys, values)) for values in itertools.product(*(GRID[k] for k in keys))]


def evaluate(entries: dict, truth: dict) -> dict:
    """Per model: the orientation, the plan of every grid setting."""
    from forcerig.body.plan import find_body
    from forcerig.body.orient import find_orientation
    from forcerig.body.plan import PLAN_RULES, _unit_orientation, classify, limb_census

    grid = settings()
    out = {}
    for key, entry in entries.items():
        field, skeleton = entry["field"], entry["skeleton"]
        model = field.model
        t0 = time.perf_counter()
        find_body(model, field, skeleton)
        seconds = time.perf_counter() - t0
        found = find_orientation(model, field, skeleton)
        unit = _unit_orientation(found, model)
        census = {}
        for combo in itertools.product(*(GRID[k] for k in CENSUS_KEYS)):
            rules = dict(zip(CENSUS_KEYS, combo))
            census[combo] = limb_census(model.vertices, field.grid.centers,
                                        model.to_unit(skeleton.positions), skeleton.parents,
                                        unit, rules, edges=skeleton.edges)
        shipped = limb_census(model.vertices, field.grid.centers,
                              model.to_unit(skeleton.positions), skeleton.parents, unit,
                              edges=skeleton.edges)
        plans = [classify(census[tuple(s[k] for k in CENSUS_KEYS)], s)[0] for s in grid]
        out[key] = {"orientation": found, "plans": plans, "shipped": classify(shipped)[0],
                    "census": shipped, "seconds": seconds,
                    "default_index": grid.index({**PLAN_RULES}) if {**PLAN_RULES} in grid
                    else None}
    return out


def leave_one_pack_out(results: dict, truth: dict, keys: list) -> dict:
    """Each model's plan under the setting chosen without its pack."""
    grid = settings()
    right = {k: np.array([p == truth[k]["plan"] for p in results[k]["plans"]]) for k in keys}
    default = results[keys[0]]["default_index"]
    packs = sorted({truth[k]["pack"] for k in keys})
    chosen = {}
    for pack in packs:
        train = [k for k in keys if truth[k]["pack"] != pack]
        score = np.sum([right[k] for k in train], axis=0)
        best = np.flatnonzero(score == score.max())
        index = default if default in best else int(best[0])
        for k in keys:
            if truth[k]["pack"] == pack:
                chosen[k] = (results[k]["plans"][index], grid[index])
    return chosen


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=DATA)
    parser.add_argument("--models", action="store_true", help="one line per model")
    parser.add_argument("--cache-only", action="store_true", help="fill the cache and stop")
    args = parser.parse_args(argv)
    if not os.path.isdir(args.data):
        print(f"skipped: no data at {args.data}")
        return 0
    truth = ground_truth()
    entries = {}
    for key in truth:
        if mesh_path(args.data, key) is None:
            continue
        entries[key] = cached(args.data, key)
        if args.cache_only:
            print(f"{key}: {entries[key]['skeleton'].n_joints} joints", flush=True)
    if args.cache_only:
        return 0
    results = evaluate(entries, truth)
    rigged = [k for k in entries if not k.startswith("meshes/")]
    meshes = [k for k in entries if k.startswith("meshes/")]
    cv = leave_one_pack_out(results, truth, rigged)

    def share(keys, ok):
        n = sum(1 for k in keys if ok(k))
        return f"{n}/{len(keys)} ({100.0 * n / max(len(keys), 1):.1f}%)"

    print(f"body plan, {len(rigged)} rigged models, {len({truth[k]['pack'] for k in rigged})} "
          "packs")
    print(f"  leave-one-pack-out (thresholds chosen on the other packs): "
          f"{share(rigged, lambda k: cv[k][0] == truth[k]['plan'])}")
    print(f"  shipped thresholds (hand-set on all of them; not held out): "
          f"{share(rigged, lambda k: results[k]['shipped'] == truth[k]['plan'])}")
    print(f"  the {len(meshes)} meshes (not in any fold; shipped thresholds): "
          f"{share(meshes, lambda k: results[k]['shipped'] == truth[k]['plan'])}")
    print("  per plan (leave-one-pack-out, rigged):")
    for plan in ("humanoid", "quadruped", "winged", "multilegged", "limbless", "generic"):
        keys = [k for k in rigged if truth[k]["plan"] == plan]
        if keys:
            found = collections.Counter(cv[k][0] for k in keys)
            print(f"    {plan:12s} {share(keys, lambda k: cv[k][0] == plan):>16s}   "
                  f"read as {dict(found)}")
    # Orientation against the artists' skeletons.
    frames = {k: artist_frame(entries[k]["reference"]) for k in rigged}
    up_known = [k for k in rigged if frames[k][0] is not None]
    front_known = [k for k in rigged if frames[k][1] is not None]
    ori = {k: results[k]["orientation"] for k in entries}
    print(f"orientation against the artists' rigs ({len(rigged)} rigged models)")
    print(f"  up:    {share(up_known, lambda k: ori[k].up_axis == frames[k][0])}")
    print(f"  front: {share(front_known, lambda k: ori[k].front_axis == frames[k][1])} "
          f"(of those whose names give a front; {len(rigged) - len(front_known)} do not)")
    both = share(front_known, lambda k: (ori[k].up_axis, ori[k].front_axis) == frames[k][:2])
    print(f"  both:  {both}")
    by_plan = collections.defaultdict(list)
    for k in rigged:
        by_plan[truth[k]["plan"]].append(k)
    for plan, keys in sorted(by_plan.items()):
        known = [k for k in keys if frames[k][1] is not None]
        print(f"    {plan:12s} up {share(keys, lambda k: ori[k].up_axis == frames[k][0]):>14s}"
              f"   front {share(known, lambda k: ori[k].front_axis == frames[k][1]):>14s}")
    seconds = [results[k]["seconds"] for k in entries]
    print(f"find_body on the cache: median {1000 * np.median(seconds):.1f} ms, max "
          f"{1000 * np.max(seconds):.1f} ms per model (load average "
          f"{os.getloadavg()[0]:.1f}; benchmarks/bench_body.py times it inside rig())")
    if args.models:
        for k in entries:
            o, c = ori[k], results[k]["census"]
            art = frames.get(k, (None, None, ""))
            plan = cv[k][0] if k in cv else results[k]["shipped"]
            mark = "" if plan == truth[k]["plan"] else "  <- plan"
            print(f"{k:45s} {truth[k]['plan']:11s} {plan:11s} up {o.up_axis} front "
                  f"{o.front_axis} artist {art[0]} {art[1]} legs {c.legs} long {c.long_limbs} "
                  f"h {c.height:.2f} l {c.length:.2f} w {c.width:.2f}{mark}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
