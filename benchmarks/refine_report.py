"""Multi-resolution refinement on the 62 shared rigged models: joint recall and precision at the
stricter tolerance (twice the artist joint's distance to the surface,
``forcerig.evaluate.surface_tolerance``), parts left without a curve, and time, for each
``max_refinement`` given; and how far refinement could lift recall at all.

    python benchmarks/refine_report.py                 # 1 (off) and the default
    python benchmarks/refine_report.py --levels 1 2 4 8
    python benchmarks/refine_report.py --whole 128 256 # also the whole model at 1/128, 1/256

Prints one line per model and level, then per level the medians, the number of parts larger
than 2% of the box diagonal left without a curve, and the median rig time. Then:

* **the upper bound** (at the finest level given): every artist joint that lies where the base
  grid holds no covering interior (farther than ``refine.COVERED_VOXELS`` base voxels from
  every covering voxel centre, :func:`forcerig.voxels.refine.covering_interior`: a part or a
  protrusion with no base interior voxel, the only place a fine curve can put a joint) is
  counted as recalled, the others as the rig finds them; "in a region" counts only those
  inside the box of a region :func:`forcerig.voxels.refine.find_thin_regions` refines;
* **refined pieces**: for each fine component, the rig's joints in it (and how many of them
  lie within an artist joint's strict tolerance) against the artist's joints in it (a point
  within 1.5 fine voxels of the component's voxel centres);
* for each model refined, the skin L1 of the artist's skeleton bound through the base grid
  and through the binding's grid (:func:`forcerig.voxels.refine.binding_grid`);
* with ``--whole``: the rig with the whole model at voxel size 1/N (refinement off), and the
  bound of a joint found by either that rig or the default one.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data"))
FOLDERS = ("rigged", "rigged_cc0", "rigged_more")


def _correct(predicted, reference, tolerance):
    """``(jp,) bool``: predicted joints within some reference joint's tolerance."""
    from forcerig.evaluate import pair_distances

    d = pair_distances(predicted, reference)
    if d.size == 0:
        return np.zeros(len(predicted), dtype=bool)
    return (d <= np.asarray(tolerance)[None, :]).any(axis=1)


def _found(predicted, reference, tolerance):
    """``(jr,) bool``: reference joints with a predicted joint within their tolerance."""
    from forcerig.evaluate import pair_distances

    d = pair_distances(predicted, reference)
    if d.size == 0:
        return np.zeros(len(reference), dtype=bool)
    return (d <= np.asarray(tolerance)[None, :]).any(axis=0)


def _in_piece(points, grid, voxels=1.5):
    """``(n,) bool``: unit-cube points within ``voxels`` fine voxels of the grid's interior."""
    from forcerig.voxels.refine import uncovered_vertices

    return ~uncovered_vertices(points, grid.origin, grid.voxel_size, grid.interior, voxels)


def _reachable(centres, joints_unit, tolerance_unit):
    """``(jr,) bool``: artist joints with a voxel centre within their tolerance (a joint
    placed perfectly at that resolution could recall them; joints are voxel centres)."""
    from scipy.spatial import cKDTree

    if len(centres) == 0:
        return np.zeros(len(joints_unit), dtype=bool)
    return cKDTree(centres).query(joints_unit)[0] <= tolerance_unit


def _skin_through(model, reference, result):
    """Skin L1 (``forcerig.evaluate.skin_l1``) of the artist's skeleton bound as the rig binds,
    through the base grid and through :func:`forcerig.voxels.refine.binding_grid`."""
    from forcerig.evaluate.skin import skin_l1
    from forcerig.voxels.refine import binding_grid
    from forcerig.binding.skinning import bind

    n_joints = len(reference.skeleton.positions)
    out = []
    for grid in (result.field.grid, binding_grid(result.field.grid, result.field.refined)):
        binding = bind(model, reference.skeleton, method=result.options.binding,
                       joints_per_vertex=result.options.joints_per_vertex, grid=grid)
        dense = np.zeros((len(binding.joints), n_joints))
        rows = np.repeat(np.arange(len(binding.joints)), binding.joints.shape[1])
        np.add.at(dense, (rows, binding.joints.ravel()), binding.weights.ravel())
        out.append(skin_l1(dense, reference.weights))
    return tuple(out)


def _targeted(model, grid, joints_unit):
    """``(uncovered, in_region)`` masks over the artist joints (unit cube)."""
    from forcerig.voxels.refine import COVERED_VOXELS, covering_interior, find_thin_regions, \
        uncovered_vertices

    coverage = covering_interior(grid)
    uncovered = uncovered_vertices(joints_unit, grid.origin, grid.voxel_size, coverage,
                                   COVERED_VOXELS)
    in_region = np.zeros(len(joints_unit), dtype=bool)
    for region in find_thin_regions(model, grid, coverage):
        in_region |= ((joints_unit >= region.low) & (joints_unit <= region.high)).all(axis=1)
    return uncovered, uncovered & in_region


def main(argv=None) -> int:
    from forcerig.core.defaults import DEFAULT_MAX_REFINEMENT

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--levels", type=int, nargs="*", default=[1, DEFAULT_MAX_REFINEMENT])
    parser.add_argument("--whole", type=int, nargs="*", default=[],
                        help="also rig the whole model at voxel size 1/N (refinement off)")
    parser.add_argument("--models", nargs="*")
    parser.add_argument("--voxel-size", type=float, help="base Voxel-Size (default: the library's)")
    parser.add_argument("--json", help="write every model's row here")
    args = parser.parse_args(argv)

    import forcerig
    from forcerig.evaluate import joint_precision_recall, surface_tolerance
    from forcerig.io.model import load
    from forcerig.pipeline import field_with, make_options
    from forcerig.voxels.refine import part_sizes
    from forcerig.voxels.unrefined import parts_without_curve
    from forcerig.skeleton import skeletonize
    from forcerig.io.reference import list_references, read_reference

    results = {level: [] for level in args.levels}
    whole = {n: [] for n in args.whole}
    bounds, pieces, skins = [], [], []
    extra = {"voxel_size": args.voxel_size} if args.voxel_size else {}
    finest = max(args.levels) if args.levels else None
    for folder in FOLDERS:
        directory = os.path.join(DATA, folder)
        if not os.path.isdir(directory):
            print(f"skipped: {directory} not found", file=sys.stderr)
            continue
        for name in list_references(directory):
            if args.models and name not in args.models:
                continue
            try:
                # bird and wasp have one vertex with no deforming weight: their skeletons
                # are measured all the same (nothing here reads the artist's weights).
                reference = read_reference(directory, name, allow_unweighted=True)
            except Exception as exc:  # said, and left out
                print(f"skipped {folder}/{name}: {exc}", file=sys.stderr)
                continue
            model = load(reference.model_path)
            tolerance = surface_tolerance(reference.skeleton)
            artist = reference.skeleton.positions
            found_at = {}
            for level in args.levels:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    clock = time.perf_counter()
                    result = forcerig.rig(model, max_refinement=level, **extra)
                    seconds = time.perf_counter() - clock
                precision, recall = joint_precision_recall(
                    result.skeleton.positions, artist, tolerance)
                found_at[level] = _found(result.skeleton.positions, artist, tolerance)
                missing = parts_without_curve(model, result.field.grid, result.field.refined)
                size = part_sizes(model)
                large = [p for p in missing if size[p] > 0.02]  # of the box diagonal
                row = dict(folder=folder, name=name, level=level, precision=precision,
                           recall=recall, joints=result.skeleton.n_joints,
                           large_missing=len(large), missing=len(missing), seconds=seconds,
                           refined=len(result.field.refined))
                results[level].append(row)
                print(f"{folder:<12} {name:<28} level {level:2d}: P {precision:.3f} "
                      f"R {recall:.3f} joints {row['joints']:3d} refined {row['refined']:3d} "
                      f"parts without curve {len(missing):3d} (>2%: {len(large):2d}) "
                      f"{seconds:6.2f}s", flush=True)
                if level == finest:
                    grid = result.field.grid
                    artist_unit = model.to_unit(artist)
                    uncovered, in_region = _targeted(model, grid, artist_unit)
                    found = found_at[level]
                    tolerance_unit = tolerance * model.scale
                    base_reach = _reachable(grid.centers, artist_unit, tolerance_unit)
                    fine_reach = base_reach.copy()
                    for piece in result.field.refined:
                        fine_reach |= _reachable(piece.field.grid.centers, artist_unit,
                                                 tolerance_unit)
                    bounds.append(dict(folder=folder, name=name, recall=float(found.mean()),
                                       reach_base=float(base_reach.mean()),
                                       reach_refined=float(fine_reach.mean()),
                                       bound=float((found | uncovered).mean()),
                                       bound_regions=float((found | in_region).mean()),
                                       uncovered=int(uncovered.sum()),
                                       in_region=int(in_region.sum()),
                                       missed_uncovered=int((uncovered & ~found).sum()),
                                       artist=len(artist)))
                    if result.field.refined:
                        skins.append((name, _skin_through(model, reference, result)))
                    rig_unit = model.to_unit(result.skeleton.positions)
                    within = _correct(result.skeleton.positions, artist, tolerance)
                    for piece in result.field.refined:
                        g = piece.field.grid
                        inside = _in_piece(rig_unit, g)
                        pieces.append(dict(folder=folder, name=name, factor=piece.factor,
                                           voxels=int(g.n_interior),
                                           joints=int(inside.sum()),
                                           correct=int((inside & within).sum()),
                                           artist=int(_in_piece(artist_unit, g).sum())))
            for n in args.whole:
                # The skeleton stages only (rig() without the binding, which at 1/256 needs
                # more memory than the joints' measure is worth).
                options = make_options(voxel_size=1.0 / n, max_refinement=1)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    clock = time.perf_counter()
                    try:
                        whole_field = field_with(model, options)
                        skeleton = skeletonize(whole_field, options.skeleton)
                    except forcerig.ForcerigError as exc:
                        print(f"{folder:<12} {name:<28} whole 1/{n}: failed: {exc}", flush=True)
                        continue
                    seconds = time.perf_counter() - clock
                precision, recall = joint_precision_recall(skeleton.positions, artist, tolerance)
                found = _found(skeleton.positions, artist, tolerance)
                union = found | found_at.get(finest, np.zeros_like(found))
                reach = _reachable(whole_field.grid.centers, model.to_unit(artist),
                                   tolerance * model.scale)
                del whole_field
                whole[n].append(dict(folder=folder, name=name, precision=precision,
                                     recall=recall, union=float(union.mean()),
                                     reach=float(reach.mean()),
                                     joints=skeleton.n_joints, seconds=seconds))
                print(f"{folder:<12} {name:<28} whole 1/{n}: P {precision:.3f} R {recall:.3f} "
                      f"joints {skeleton.n_joints:3d} {seconds:6.2f}s", flush=True)
    print()
    for level, rows in results.items():
        if not rows:
            continue
        p = np.array([r["precision"] for r in rows])
        r = np.array([r["recall"] for r in rows])
        print(f"level {level:2d} ({len(rows)} models): median precision {np.median(p):.4f} "
              f"mean {p.mean():.4f}; median recall {np.median(r):.4f} mean {r.mean():.4f}; "
              f"parts >2% without a curve {sum(x['large_missing'] for x in rows)} in "
              f"{sum(x['large_missing'] > 0 for x in rows)} models; median seconds "
              f"{np.median([x['seconds'] for x in rows]):.3f}")
        for folder in FOLDERS:
            sel = [x for x in rows if x["folder"] == folder]
            if sel:
                print(f"   {folder:<12} {len(sel):2d} models: median P "
                      f"{np.median([x['precision'] for x in sel]):.4f} R "
                      f"{np.median([x['recall'] for x in sel]):.4f}")
    if len(args.levels) > 1:
        base, top = results[args.levels[0]], results[finest]
        changed = [(a, b) for a, b in zip(base, top)
                   if (a["precision"], a["recall"], a["joints"]) !=
                   (b["precision"], b["recall"], b["joints"])]
        print(f"\n{len(changed)} of {len(top)} models change from level {args.levels[0]} to "
              f"{finest}:")
        for a, b in changed:
            print(f"   {b['name']:<28} P {a['precision']:.3f} -> {b['precision']:.3f}  "
                  f"R {a['recall']:.3f} -> {b['recall']:.3f}  joints {a['joints']} -> "
                  f"{b['joints']}")
    if bounds:
        total = sum(b["artist"] for b in bounds)
        print(f"\nUpper bound at level {finest} ({len(bounds)} models, {total} artist joints): "
              f"{sum(b['uncovered'] for b in bounds)} artist joints lie where the base grid "
              f"holds no covering interior ({sum(b['missed_uncovered'] for b in bounds)} of "
              f"them missed), {sum(b['in_region'] for b in bounds)} of them in a refined "
              f"region, in {sum(b['uncovered'] > 0 for b in bounds)} models.")
        print(f"   median recall {np.median([b['recall'] for b in bounds]):.4f}; all those "
              f"joints recalled: {np.median([b['bound'] for b in bounds]):.4f} (mean "
              f"{np.mean([b['bound'] for b in bounds]):.4f}); those in a refined region: "
              f"{np.median([b['bound_regions'] for b in bounds]):.4f}")
        print(f"   joints with an interior voxel centre within their tolerance (the recall of "
              f"a perfect placement): base grid median "
              f"{np.median([b['reach_base'] for b in bounds]):.4f}, with the fine pieces "
              f"{np.median([b['reach_refined'] for b in bounds]):.4f}")
    if pieces:
        print(f"\nRefined pieces ({len(pieces)}): the rig's joints in each against the "
              f"artist's")
        for p in pieces:
            print(f"   {p['name']:<28} x{p['factor']:<2d} {p['voxels']:6d} voxels: rig "
                  f"{p['joints']:2d} joints ({p['correct']} within an artist joint's "
                  f"tolerance), artist {p['artist']:2d}")
        print(f"   total: rig {sum(p['joints'] for p in pieces)} ("
              f"{sum(p['correct'] for p in pieces)} within tolerance), artist "
              f"{sum(p['artist'] for p in pieces)}; median per piece rig "
              f"{np.median([p['joints'] for p in pieces]):.1f}, artist "
              f"{np.median([p['artist'] for p in pieces]):.1f}")
    if skins:
        print("\nThe artist's skeleton bound by the rig's binding, skin L1 against the artist's "
              "weights: through the base grid -> through refine.binding_grid")
        for name, (base, fine) in skins:
            print(f"   {name:<28} {base:.4f} -> {fine:.4f}")
    for n, rows in whole.items():
        if rows:
            print(f"\nwhole model at 1/{n} ({len(rows)} models, refinement off): median "
                  f"precision {np.median([r['precision'] for r in rows]):.4f}, median recall "
                  f"{np.median([r['recall'] for r in rows]):.4f}; found by it or by level "
                  f"{finest}: median {np.median([r['union'] for r in rows]):.4f}; a perfect "
                  f"placement's recall {np.median([r['reach'] for r in rows]):.4f}; median "
                  f"seconds {np.median([r['seconds'] for r in rows]):.2f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump({"levels": {str(k): v for k, v in results.items()}, "bounds": bounds,
                       "pieces": pieces, "whole": {str(k): v for k, v in whole.items()}},
                      handle, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
