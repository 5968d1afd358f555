"""Retargeting, measured: round trip, fidelity, plausibility and speed (issue 20's targets).

    PYTHONPATH=src python benchmarks/retarget_report.py                 # artists' rigs
    PYTHONPATH=src python benchmarks/retarget_report.py --rigs forcerig # forcerig's rigs
    PYTHONPATH=src python benchmarks/retarget_report.py --models        # one line per rig x clip
    PYTHONPATH=src python benchmarks/retarget_report.py --no-feet       # without the foot IK
    PYTHONPATH=src python benchmarks/retarget_report.py --rigs forcerig --cache DIR  # rigs kept

* **Round trip**: every shipped clip onto the skeleton it was made for (``root_motion`` off):
  the largest world-rotation error (degrees) and joint-position error (fraction of the height)
  over all bones and frames. Target: 0.1 degree, 1e-4.
* **Fidelity**: every humanoid clip (the shipped ones, the other humanoid clips of
  ``../shared/data/clips`` and ``tests/data/cmu_like_walk.bvh``) onto every humanoid rig of
  ``../shared/data/rigged*``: the angle between each mapped bone's world direction in the rig
  (joint to the joint of its child role) and the clip's same bone, turned into the rig's frame,
  over all frames; per pack and overall the median. Quadruped clips onto quadruped rigs alike.
  Target: median at most 10 degrees.
* **Plausibility** on the same rigs, every frame (skinned with the rig's own weights): the
  largest vertex displacement from its rest place carried along by the hips' travel over the
  ground (target at most 1.5 heights); for walks and runs, the share of frames whose lowest
  vertex is within 3% of the height of the floor (the rest pose's lowest vertex; target at
  least 90%; beside it the same for the rig's foot and toe joints against their rest height,
  the motion without the skin, and the share of frames the clip's own lowest foot or toe
  joint is within 3% of its lowest, on its own skeleton: a run with flight phases cannot do
  better), the hips' advance along the rig's front (target > 0), and, for every clip, the
  95th percentile and the largest per-frame motion of feet in contact (target under 2% of
  the height). Walks and runs (run, sprint, gallop) are summed up apart.
* **Speed**: a 10-second clip at 30 fps (the walk, looped) onto a 20,000-vertex rig, warm:
  retargeting plus the glTF animation channels (target at most 0.5 s); skinning every frame is
  timed beside it.

``--rigs artists`` reads each ``NAME.joints.json`` / ``.bind.obj`` / ``.skin.npz`` (deforming
joints; roles from the bone names, :func:`forcerig.body.names.roles_of`); ``--rigs forcerig``
rigs each ``NAME.bind.obj`` with forcerig (``body=`` the plan where the option exists) and uses
the skeleton's own roles, skipping rigs that carry none. The retargeting constants (contact
height and speed, ramp, band) were set before any of these rigs was measured and are not tuned
on them; figures are reported per source pack.
"""

from __future__ import annotations

import argparse
import collections
import glob
import os
import sys
import time

import numpy as np
from scipy.spatial.transform import Rotation

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DATA = os.path.normpath(os.path.join(ROOT, "..", "shared", "data"))
sys.path.insert(0, os.path.join(ROOT, "src"))
sys.path.insert(0, HERE)

from forcerig.body.names import roles_of  # noqa: E402
from forcerig.body.roles import humanoid_structure, quadruped_structure  # noqa: E402
from forcerig.motion.clip import rotation_part  # noqa: E402
from forcerig.motion.library import library_entries  # noqa: E402
from forcerig.motion.read import read_clip  # noqa: E402
from forcerig.motion.retarget import Target, retarget, _frame  # noqa: E402

FOLDERS = ("rigged", "rigged_cc0", "rigged_more", "rigged_named")
LOCOMOTION = ("walk", "run", "gallop", "sprint")
RUNS = ("run", "gallop", "sprint")
FEET = ("foot", "toe", "front_foot", "front_toe", "back_foot", "back_toe")


def _kinds():
    try:
        from names_report import sources
    except ImportError:
        return {}
    out = {}
    for folder in FOLDERS:
        path = os.path.join(DATA, folder)
        if os.path.isdir(path):
            for name, (pack, kind) in sources(path).items():
                plan = ("humanoid" if "humanoid" in kind else
                        "quadruped" if "quadruped" in kind else None)
                out[(folder, name)] = (pack, plan)
    return out


def artist_rigs(plans):
    """``(pack, name, plan, target, vertices, weights)`` of every artist rig of ``plans``."""
    from forcerig.io.reference import read_reference
    from forcerig.io.model import load

    for (folder, name), (pack, plan) in sorted(_kinds().items()):
        if plan not in plans:
            continue
        directory = os.path.join(DATA, folder)
        if not os.path.isfile(os.path.join(directory, name + ".joints.json")):
            continue
        try:
            ref = read_reference(directory, name, allow_unweighted=True)
        except Exception as exc:  # a rig the reader refuses is reported, not fatal
            print(f"  skip {folder}/{name}: {exc}")
            continue
        sk = ref.skeleton
        roles = roles_of(sk.names, sk.parents, sk.positions, plan)
        if "hips" not in roles:
            print(f"  skip {folder}/{name}: its bone names give no roles")
            continue
        bind = np.repeat(np.eye(4)[None], sk.n_joints, axis=0)
        bind[:, :3, 3] = sk.positions
        target = Target(names=tuple(sk.names), parents=np.asarray(sk.parents), roles=roles,
                        bind=bind, plan=plan, source=name)
        vertices = load(ref.model_path).input_vertices
        yield pack, name, plan, target, vertices, ref.weights


def forcerig_rigs(plans, cache=None):
    """The same models rigged by forcerig (with the body plan where the option exists);
    ``cache``, a folder, keeps each rig's arrays between runs (delete it after changing the
    rigging)."""
    import forcerig

    for (folder, name), (pack, plan) in sorted(_kinds().items()):
        if plan not in plans:
            continue
        path = os.path.join(DATA, folder, name + ".bind.obj")
        if not os.path.isfile(path):
            continue
        kept = os.path.join(cache, f"{folder}_{name}.npz") if cache else None
        if kept and os.path.isfile(kept):
            z = np.load(kept, allow_pickle=False)
            if not z["ok"]:
                print(f"  skip {folder}/{name}: {z['why']}")
                continue
            roles = tuple(r or None for r in z["roles"].tolist())
            bind = np.repeat(np.eye(4)[None], len(roles), axis=0)
            bind[:, :3, 3] = z["positions"]
            target = Target(names=tuple(z["names"].tolist()), parents=z["parents"],
                            roles=roles, bind=bind, plan=plan, source=name,
                            up=z["up"] if z["up"].size else None,
                            front=z["front"] if z["front"].size else None)
            yield pack, name, plan, target, z["vertices"], z["weights"]
            continue
        for item in _rig_one(forcerig, path, folder, name, pack, plan):
            if kept:
                os.makedirs(cache, exist_ok=True)
                if isinstance(item, str):
                    np.savez(kept, ok=False, why=item)
                else:
                    t = item[3]
                    np.savez(kept, ok=True, names=np.array(t.names), parents=t.parents,
                             roles=np.array([r or "" for r in t.roles]), positions=t.positions,
                             up=np.zeros(0) if t.up is None else np.asarray(t.up, float),
                             front=np.zeros(0) if t.front is None else np.asarray(t.front, float),
                             vertices=item[4], weights=item[5])
            if isinstance(item, str):
                print(f"  skip {folder}/{name}: {item}")
            else:
                yield item


def _rig_one(forcerig, path, folder, name, pack, plan):
    """One rig's ``(pack, name, plan, target, vertices, weights)``, or why there is none."""
    try:
        rig = forcerig.rig(path, body=plan)
    except TypeError:  # no body option yet
        rig = forcerig.rig(path)
    except Exception as exc:
        yield str(exc)
        return
    roles = getattr(rig.skeleton, "roles", None)
    if roles is None or not any(roles):
        yield "forcerig's rig carries no roles"
        return
    sk = rig.skeleton
    bind = np.repeat(np.eye(4)[None], sk.n_joints, axis=0)
    bind[:, :3, 3] = sk.positions
    body = getattr(rig, "body", None)
    target = Target(names=tuple(sk.names), parents=np.asarray(sk.parents),
                    roles=tuple(roles), bind=bind, plan=plan, source=name,
                    up=getattr(body, "up", None), front=getattr(body, "front", None))
    weights = np.zeros((len(rig.model.input_vertices), sk.n_joints))
    rows = np.arange(len(weights))[:, None]
    np.add.at(weights, (np.broadcast_to(rows, rig.binding.joints.shape), rig.binding.joints),
              rig.binding.weights)
    yield pack, name, plan, target, rig.model.input_vertices, weights


def clips_for(plan):
    """``(label, clip)`` of the shipped clips of ``plan`` and, for humanoids, the other clips
    of ``../shared/data/clips`` and the CMU-like BVH of the tests."""
    out = [(f"{e.name}", read_clip(e.name, plan=plan)) for e in library_entries()
           if e.plan == plan]
    shipped = {os.path.basename(e.file) for e in library_entries()}
    for path in sorted(glob.glob(os.path.join(DATA, "clips", "*.glb"))):
        if os.path.basename(path) in shipped:
            continue
        clip = read_clip(path)
        if clip.plan == plan:
            out.append((os.path.splitext(os.path.basename(path))[0], clip))
    cmu = os.path.join(ROOT, "tests", "data", "cmu_like_walk.bvh")
    if plan == "humanoid" and os.path.isfile(cmu):
        out.append(("cmu_like_walk.bvh", read_clip(cmu)))
    return out


def _structure(plan):
    if plan == "quadruped":
        return dict(quadruped_structure(n_spine=6, n_neck=4, n_tail=10, jaw=True, ears=True))
    return dict(humanoid_structure(fingers=True))


def bone_pairs(target, clip, plan):
    """(rig joint, rig child, clip bone, clip child) of every bone whose two ends have roles on
    both sides: the bone from a role to its nearest descendant role present on both."""
    structure = _structure(plan)
    rig_of = {r: k for k, r in enumerate(target.roles) if r}
    clip_of = {r: k for k, r in enumerate(clip.roles) if r}
    out = []
    for child, parent in structure.items():
        if child not in rig_of or child not in clip_of:
            continue
        while parent is not None and not (parent in rig_of and parent in clip_of):
            parent = structure.get(parent)
        if parent is None:
            continue
        out.append((rig_of[parent], rig_of[child], clip_of[parent], clip_of[child]))
    return out


def skin_positions(vertices, weights, motion, target, frames):
    """Skinned vertices ``(len(frames), n, 3)`` by linear blend skinning: per frame the
    weighted sum of the joints' ``3 x 4`` transforms, one matrix product."""
    m = motion.skinning(target.bind)[frames]                      # (f, j, 3, 4)
    out = np.empty((len(frames), len(vertices), 3))
    for i in range(len(frames)):
        blended = (weights @ m[i].reshape(len(m[i]), 12)).reshape(-1, 3, 4)   # (n, 3, 4)
        out[i] = np.einsum("nab,nb->na", blended[:, :, :3], vertices) + blended[:, :, 3]
    return out


def measure(target, vertices, weights, label, clip, plan, feet=True):
    motion = retarget(clip, target, feet=feet)
    rig_pos = motion.positions
    c_pos = clip.world()[..., :3, 3]
    G = motion.frame
    angles = []
    for rj, rk, cj, ck in bone_pairs(target, clip, plan):
        u = rig_pos[:, rk] - rig_pos[:, rj]
        v = (c_pos[:, ck] - c_pos[:, cj]) @ G.T
        nu, nv = np.linalg.norm(u, axis=1), np.linalg.norm(v, axis=1)
        ok = (nu > 1e-9) & (nv > 1e-9)
        cos = np.einsum("fa,fa->f", u[ok], v[ok]) / (nu[ok] * nv[ok])
        angles.append(np.degrees(np.arccos(np.clip(cos, -1, 1))))
    angles = np.concatenate(angles) if angles else np.zeros(0)
    height = float(np.ptp(vertices, axis=0).max())
    frame = _frame({r: target.positions[k] for k, r in enumerate(target.roles) if r},
                   target.up, target.front)
    up, front = frame[:, 1], frame[:, 2]
    skinned = skin_positions(vertices, weights, motion, target, np.arange(motion.n_frames))
    hips = target.roles.index("hips")
    # a vertex's rest place travels with the root over the ground (a walk goes somewhere)
    travel = rig_pos[:, hips] - target.positions[hips]
    travel = travel - np.outer(travel @ up, up)
    moved = float(np.linalg.norm(skinned - vertices[None] - travel[:, None], axis=2).max()) / height
    floor = float((vertices @ up).min())
    lowest = (skinned @ up).min(axis=1)
    on_floor = float(np.mean(np.abs(lowest - floor) < 0.03 * height))
    # the clip's own feet (foot and toe roles; every joint where it has none): how often its
    # lowest one is within 3% of its height of the lowest it goes (a run in flight is not)
    clip_up = clip.up if clip.up is not None else np.array([0.0, 1.0, 0.0])
    c_feet = [k for k, r in enumerate(clip.roles) if r and r.split(".")[0] in FEET] or \
        list(range(clip.n_bones))
    clip_low = (c_pos[:, c_feet] @ clip_up).min(axis=1)
    clip_height = float(np.ptp(clip.rest_world()[1], axis=0).max())
    clip_floor = float(np.mean(clip_low - clip_low.min() < 0.03 * clip_height))
    # the rig's foot joints the same way, against their rest height: the retargeting alone,
    # without the skin binding (a sole bound to the thigh swings with it)
    r_feet = [k for k, r in enumerate(target.roles) if r and r.split(".")[0] in FEET]
    joint_floor = float("nan")
    if r_feet:
        r_low = (rig_pos[:, r_feet] @ up).min(axis=1)
        rest_low = float((target.positions[r_feet] @ up).min())
        joint_floor = float(np.mean(np.abs(r_low - rest_low) < 0.03 * height))
    advance = float((rig_pos[-1, hips] - rig_pos[0, hips]) @ front) / height
    slides = []
    for k, foot in enumerate(motion.feet):
        both = motion.contact[1:, k] & motion.contact[:-1, k]
        step = np.linalg.norm(np.diff(rig_pos[:, foot], axis=0), axis=1)[both] / height
        slides.append(step)
    slides = np.concatenate(slides) if slides else np.zeros(0)
    return {"label": label, "angles": angles, "moved": moved, "on_floor": on_floor,
            "clip_floor": clip_floor, "joint_floor": joint_floor,
            "slide_max": float(slides.max()) if len(slides) else float("nan"),
            "advance": advance, "slide95": float(np.percentile(slides, 95)) if len(slides) else
            float("nan"), "locomotion": any(w in label.lower() for w in LOCOMOTION)}


def round_trip():
    print("Round trip (each shipped clip onto its own skeleton; target 0.1 deg, 1e-4 height):")
    worst_r = worst_p = 0.0
    for e in library_entries():
        clip = read_clip(e.name, plan=e.plan)
        bind, rest = clip.rest_world()
        target = Target(names=clip.names, parents=clip.parents, roles=clip.roles, bind=bind,
                        plan=clip.plan)
        motion = retarget(clip, target, root_motion=False)
        world = clip.world()
        n = world.shape[0] * world.shape[1]
        got = Rotation.from_quat(motion.rotations.reshape(-1, 4)) * Rotation.from_matrix(
            np.broadcast_to(rotation_part(bind), world.shape[:2] + (3, 3)).reshape(n, 3, 3))
        want = Rotation.from_matrix(rotation_part(world).reshape(n, 3, 3))
        degrees = float(np.degrees((want.inv() * got).magnitude()).max())
        height = float(np.ptp(rest, axis=0).max())
        position = float(np.linalg.norm(motion.positions - world[..., :3, 3], axis=2).max()) / height
        worst_r, worst_p = max(worst_r, degrees), max(worst_p, position)
        print(f"  {e.plan:9s} {e.name:7s} {clip.n_bones:3d} bones {clip.n_frames:3d} frames  "
              f"rotation {degrees:.2e} deg  position {position:.2e}")
    print(f"  worst: {worst_r:.2e} deg, {worst_p:.2e} of the height\n")


def speed():
    from forcerig.export.gltf.animation import motion_channels

    clip = read_clip("walk")
    cycle = clip.n_frames - 1
    repeats = int(np.ceil(300 / cycle))
    import dataclasses

    long = dataclasses.replace(
        clip, rotations=np.concatenate([clip.rotations[:-1]] * repeats)[:300],
        translations=np.concatenate([clip.translations[:-1]] * repeats)[:300],
        scales=np.concatenate([clip.scales[:-1]] * repeats)[:300])
    rig = None
    for _, name, _, target, vertices, weights in artist_rigs(("humanoid",)):
        if rig is None or abs(len(vertices) - 20000) < abs(len(rig[1]) - 20000):
            rig = (target, vertices, weights, name)
    if rig is None:
        print("Speed: no humanoid rig in ../shared/data")
        return
    target, vertices, weights, name = rig
    # a 20,000-vertex rig: the nearest model's mesh, its vertices repeated up to 20,000
    take = np.resize(np.arange(len(vertices)), 20000)
    vertices, weights = vertices[take], weights[take]
    document = {"nodes": [{"name": n, "translation": list(map(float, p))}
                          for n, p in zip(target.names, target.positions)]}
    for j, p in enumerate(target.parents):
        if p >= 0:
            document["nodes"][p].setdefault("children", []).append(j)
            document["nodes"][j]["translation"] = list(map(float, target.positions[j]
                                                            - target.positions[p]))
    joint_nodes = list(range(len(target.names)))
    times, skins = [], []
    for _ in range(4):
        start = time.perf_counter()
        motion = retarget(long, target)
        motion_channels(document, joint_nodes, target, motion)
        times.append(time.perf_counter() - start)
        start = time.perf_counter()
        skin_positions(vertices, weights, motion, target, np.arange(0, 300, 30))
        skins.append((time.perf_counter() - start) * 30)
    print(f"Speed ({name}, {len(target.names)} joints, 20,000 vertices, 300 frames, warm):")
    print(f"  retarget + glTF channels: {min(times[1:]):.3f} s (median {np.median(times[1:]):.3f});"
          f" target 0.5 s")
    print(f"  skinning all 300 frames (dense numpy, for the plausibility checks): "
          f"{min(skins[1:]):.2f} s\n")


def _worst(rs, key, pick=min):
    values = [r[key] for r in rs if not np.isnan(r[key])]
    return pick(values) if values else float("nan")


def summary(plan, rows, per_pack, rigs):
    """Per source pack and overall: fidelity (median over every mapped bone and frame), the
    largest vertex move; for walks and runs apart, the worst rig x clip's share of frames on
    the floor (skinned vertices; foot joints; the clip's own feet), the least hips' advance,
    and the feet in contact's motion per frame (95th percentile, largest) over every clip."""
    print(f"{plan}: {len({r['name'] for r in rows})} rigs x {len({r['label'] for r in rows})} "
          f"clips ({rigs}' rigs)")
    print(f"  {'pack':40s} {'rigs':>4s} {'fidelity':>8s} {'moved':>5s} {'walk floor':>10s} "
          f"{'run floor':>9s} {'advance':>7s} {'slide95':>7s} {'slidemax':>8s}")
    for pack, rs in sorted(per_pack.items()):
        walks = [r for r in rs if r["locomotion"] and not any(w in r["label"] for w in RUNS)]
        runs = [r for r in rs if r["locomotion"] and any(w in r["label"] for w in RUNS)]
        print(f"  {pack[:40]:40s} {len({r['name'] for r in rs}):4d} "
              f"{np.median(np.concatenate([r['angles'] for r in rs])):7.1f}° "
              f"{max(r['moved'] for r in rs):5.2f} "
              f"{_worst(walks, 'on_floor'):10.0%} {_worst(runs, 'on_floor'):9.0%} "
              f"{_worst(walks + runs, 'advance'):+7.2f} "
              f"{_worst(rs, 'slide95', max):7.3f} {_worst(rs, 'slide_max', max):8.3f}")
    def med(rs, q=50):
        return float(np.percentile(np.concatenate([r["angles"] for r in rs]), q))

    by_clip = collections.defaultdict(list)
    for r in rows:
        by_clip[r["label"]].append(r)
    print("  fidelity per clip (median over its rigs' mapped bones and frames; 90th percentile): "
          + ", ".join(f"{c} {med(rs):.1f} ({med(rs, 90):.0f})" for c, rs in by_clip.items()))
    print(f"  all: fidelity median {np.median(np.concatenate([r['angles'] for r in rows])):.1f}"
          f" deg (target <= 10); per pack at worst "
          f"{max(np.median(np.concatenate([r['angles'] for r in rs])) for rs in per_pack.values()):.1f}"
          f"; 90th percentile {np.percentile(np.concatenate([r['angles'] for r in rows]), 90):.1f}"
          f"; largest vertex move {max(r['moved'] for r in rows):.2f} heights (<= 1.5)")
    for kind, rs in (("walks", [r for r in rows if r["locomotion"]
                                and not any(w in r["label"] for w in RUNS)]),
                     ("runs", [r for r in rows if r["locomotion"]
                               and any(w in r["label"] for w in RUNS)])):
        if not rs:
            continue
        share = np.array([r["on_floor"] for r in rs])
        print(f"  {kind} ({len(rs)} rig x clip): lowest vertex on the floor in >= 90% of frames "
              f"for {np.mean(share >= 0.9):.0%} of them (median {np.median(share):.0%}, worst "
              f"{share.min():.0%}); foot joints: {np.mean(np.array([r['joint_floor'] for r in rs]) >= 0.9):.0%}"
              f"; the clips' own feet: {np.mean(np.array([r['clip_floor'] for r in rs]) >= 0.9):.0%}"
              f"; hips advance at least {min(r['advance'] for r in rs):+.2f} heights (> 0)")
    print(f"  feet in contact, every clip: 95th percentile of the per-frame motion at worst "
          f"{_worst(rows, 'slide95', max):.3f} heights (< 0.02; under 0.02 for "
          f"{np.mean([r['slide95'] < 0.02 for r in rows if not np.isnan(r['slide95'])]):.0%} of "
          f"rig x clip), largest {_worst(rows, 'slide_max', max):.3f}")
    print()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rigs", choices=("artists", "forcerig"), default="artists")
    parser.add_argument("--models", action="store_true", help="one line per rig and clip")
    parser.add_argument("--skip-speed", action="store_true")
    parser.add_argument("--no-feet", action="store_true",
                        help="retarget without planting the feet (the comparison for the IK)")
    parser.add_argument("--plans", default="humanoid,quadruped")
    parser.add_argument("--clips", default="", help="only clips whose label holds one of these "
                                                    "comma-separated words")
    parser.add_argument("--skip-round-trip", action="store_true")
    parser.add_argument("--cache", default=None, help="with --rigs forcerig: a folder keeping "
                        "the rigs between runs")
    args = parser.parse_args(argv)
    if not os.path.isdir(DATA):
        print(f"no data at {DATA}: nothing to measure")
        return 0
    if not args.skip_round_trip:
        round_trip()
    rigs = (artist_rigs if args.rigs == "artists" else
            lambda plans: forcerig_rigs(plans, cache=args.cache))
    for plan in args.plans.split(","):
        clips = clips_for(plan)
        if args.clips:
            words = args.clips.split(",")
            clips = [(label, clip) for label, clip in clips if any(w in label for w in words)]
        per_pack = collections.defaultdict(list)
        rows = []
        for pack, name, _, target, vertices, weights in rigs((plan,)):
            for label, clip in clips:
                try:
                    r = measure(target, vertices, weights, label, clip, plan,
                                feet=not args.no_feet)
                except Exception as exc:
                    print(f"  {name} x {label}: refused: {exc}")
                    continue
                r["pack"], r["name"] = pack, name
                per_pack[pack].append(r)
                rows.append(r)
                if args.models:
                    print(f"  {name:30s} {label:24s} median {np.median(r['angles']):5.1f} deg  "
                          f"moved {r['moved']:.2f}  floor {r['on_floor']:.0%} "
                          f"(joints {r['joint_floor']:.0%}, clip's {r['clip_floor']:.0%})  "
                          f"advance {r['advance']:+.2f}  slide95 {r['slide95']:.3f} "
                          f"max {r['slide_max']:.3f}")
        if not rows:
            continue
        summary(plan, rows, per_pack, args.rigs)
    if not args.skip_speed:
        speed()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
