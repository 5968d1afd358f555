"""Cross-validated quality of the joint placements on the 62 artist-rigged models.

    python benchmarks/crossval.py                 # the table (per folder and overall)
    python benchmarks/crossval.py --folds 5 --json out/cv.json

Every model of ``../shared/data/rigged``, ``rigged_cc0`` and ``rigged_more`` is rigged once up
to its cleaned chains (force field, thinning, connection, clean-up at the default options);
that part is cached in ``out/cv_cache/`` (one pickle per model, rebuilt when missing), so each
placement is measured by re-running the placement and the last steps only. Placements:

* ``rules``: today's rules (:func:`forcerig.skeleton.place_chain_joints`), the default;
* ``even``: a joint every four voxels along each chain;
* ``learned``: :mod:`forcerig.skeleton.placement`, trained under grouped k-fold cross-validation: the
  models are grouped by source pack (each folder's ``SOURCES.md``: a Quaternius pack folder,
  otherwise the source repository), and every model is scored by a placement trained on the
  other folds' packs only; the hyper-parameters are fixed in :mod:`forcerig.skeleton.placement`, not
  chosen on any fold;
* ``paper``: ``method="paper"``, the plain pipeline (one voxel size, no refinement).

The fields are computed at ``forcerig.rig``'s defaults, so the multi-resolution pieces of thin
parts (:mod:`forcerig.voxels.refine`) join every placement's skeleton as they do in a rig; the
placements only act on the base grid's chains.

Metrics as in :func:`forcerig.evaluate.evaluate_skeleton`; *strict* precision and recall use
:func:`forcerig.evaluate.surface_tolerance` (twice the artist joint's distance to the surface).
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import re
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data"))
FOLDERS = ("rigged", "rigged_cc0", "rigged_more")
CACHE = os.path.normpath(os.path.join(HERE, "..", "out", "cv_cache"))
CACHE_VERSION = 3


def source_packs(directory: str) -> dict:
    """Model name to its source pack, from the folder's ``SOURCES.md`` (for ``rigged`` the data
    root's): the Quaternius pack folder (``Characters and Animals/PACK/``), else the source
    repository (``owner/name @``; "same repo" repeats the row above's)."""
    path = os.path.join(directory, "SOURCES.md")
    if not os.path.exists(path):
        path = os.path.join(os.path.dirname(os.path.normpath(directory)), "SOURCES.md")
    packs: dict = {}
    last = None
    with open(path, encoding="utf-8") as handle:
        for line in handle:
            m = re.match(r"\|\s*`([^`]+)`\s*\|", line)
            if not m:
                continue
            name = m.group(1)
            pack = re.search(r"Characters and Animals/([^/]+)/", line)
            if pack:
                packs[name] = "quaternius: " + " ".join(pack.group(1).replace("(two spaces)", "")
                                                        .split())
                continue
            repo = re.search(r"([\w.-]+/[\w.-]+) @ [0-9a-f]{7,40}", line)
            if repo:
                last = repo.group(1)
                packs[name] = last
            elif "same repo" in line and last:
                packs[name] = last
    return packs


def model_list(data: str = DATA) -> list:
    """``(folder, name, pack)`` of every rigged model, in folder then name order."""
    from forcerig.io.reference import list_references

    out = []
    for folder in FOLDERS:
        directory = os.path.join(data, folder)
        if not os.path.isdir(directory):
            continue
        packs = source_packs(directory)
        for name in list_references(directory):
            out.append((folder, name, packs.get(name, f"{folder}/{name}")))
    return out


def cached(data: str, folder: str, name: str) -> dict:
    """The expensive part of one model, from ``out/cv_cache`` or computed and stored."""
    os.makedirs(CACHE, exist_ok=True)
    path = os.path.join(CACHE, f"{folder}__{name}.pkl")
    if os.path.exists(path):
        with open(path, "rb") as handle:
            entry = pickle.load(handle)
        if entry.get("version") == CACHE_VERSION:
            return entry
    from forcerig.evaluate import evaluate_skeleton, local_shape_diameter
    from forcerig.field.force import force_field
    from forcerig.io.model import load
    from forcerig.pipeline import make_options
    from forcerig.io.reference import read_reference
    from forcerig.skeleton import SkeletonOptions, clean_chains, skeletonize

    reference = read_reference(os.path.join(data, folder), name, allow_unweighted=True)
    model = load(reference.model_path)
    o = make_options()
    field = force_field(model, voxel_size=o.voxel_size, octree_level=o.octree_level,
                        n_rays=o.n_rays, directions=o.directions, backend=o.backend,
                        max_refinement=o.max_refinement)
    stage = clean_chains(field, o.skeleton)
    vertices = np.asarray(model.input_vertices, dtype=np.float64)
    faces = np.asarray(model.input_faces, dtype=np.int64)
    ref = reference.skeleton
    diameter = local_shape_diameter(np.asarray(ref.positions), vertices, faces)
    entry = {"version": CACHE_VERSION, "field": field, "stage": stage, "reference": ref,
             "vertices": vertices, "faces": faces, "diameter": diameter}
    p = make_options(method="paper")  # the paper's one voxel size, no refinement
    paper_field = field if p.max_refinement == o.max_refinement else force_field(
        model, voxel_size=p.voxel_size, octree_level=p.octree_level, n_rays=p.n_rays,
        directions=p.directions, backend=p.backend, max_refinement=p.max_refinement)
    paper = skeletonize(paper_field, p.skeleton)
    entry["paper"] = measure(paper, entry)
    tmp = path + ".tmp"
    with open(tmp, "wb") as handle:
        pickle.dump(entry, handle, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)
    return entry


def measure(skeleton, entry: dict) -> dict:
    """Skeleton metrics at both tolerances."""
    from forcerig.evaluate import evaluate_skeleton, joint_precision_recall, surface_tolerance

    ref = entry["reference"]
    mesh = (entry["vertices"], entry["faces"])
    row = evaluate_skeleton(skeleton, ref, mesh, tolerance=entry["diameter"])
    p, r = joint_precision_recall(np.asarray(skeleton.positions), np.asarray(ref.positions),
                                  surface_tolerance(ref))
    row["strict_precision"], row["strict_recall"] = p, r
    return row


def skeleton_with(entry: dict, placement: str, options=None, trained=None):
    """The skeleton of a cached model with a placement (``rules``, ``even`` or a trained
    :class:`forcerig.skeleton.placement.Placement` given as ``trained``)."""
    from forcerig.skeleton.placement import chain_table, place_with
    from forcerig.skeleton import SkeletonOptions, finish_skeleton, place_joints

    options = options or SkeletonOptions()
    field, stage = entry["field"], entry["stage"]
    if trained is not None:
        joints = place_with(trained, chain_table(field, stage), float(field.grid.voxel_size))
    else:
        import dataclasses

        joints = place_joints(field, stage, dataclasses.replace(options, placement=placement))
    return finish_skeleton(field, stage, joints, options)


def crossvalidate(entries: list, groups: list, folds: int = 5, options=None, seed: int = 0,
                  progress=None) -> list:
    """Learned-placement skeletons of every entry, each from a placement trained on the other
    folds (grouped k-fold over ``groups``)."""
    from sklearn.model_selection import GroupKFold

    from forcerig.skeleton.placement import chain_table, fit_placement, training_rows

    tables = [chain_table(e["field"], e["stage"]) for e in entries]
    rows = [training_rows(e["field"], e["stage"], e["reference"].positions,
                          e["reference"].surface_distance, table=t)
            for e, t in zip(entries, tables)]
    out = [None] * len(entries)
    splitter = GroupKFold(n_splits=folds)
    for fold, (train, test) in enumerate(splitter.split(np.zeros(len(entries)), groups=groups)):
        placement = fit_placement(np.vstack([rows[i][0] for i in train]),
                                  np.concatenate([rows[i][1] for i in train]),
                                  np.vstack([rows[i][2] for i in train]),
                                  np.concatenate([rows[i][3] for i in train]), seed=seed)
        for i in test:
            out[i] = skeleton_with(entries[i], "learned", options, trained=placement)
        if progress:
            progress(fold + 1, folds)
    return out


KEYS = (("cd_j2j", "CD-J2J", ".3f"), ("cd_b2b", "CD-B2B", ".3f"),
        ("joint_ratio", "ratio", ".2f"), ("joint_precision", "prec", ".2f"),
        ("joint_recall", "rec", ".2f"), ("strict_precision", "prec*", ".2f"),
        ("strict_recall", "rec*", ".2f"))


def table(results: dict, models: list) -> str:
    """Markdown: per folder and overall, medians per placement, worst CD-J2J and joint ratio."""
    lines = ["| placement | models | " + " | ".join(k[1] for k in KEYS)
             + " | max CD-J2J | max ratio | ratio > 2 |",
             "|---|---|" + "---:|" * (len(KEYS) + 3)]
    scopes = [(f, [i for i, m in enumerate(models) if m[0] == f]) for f in FOLDERS]
    scopes.append(("all", list(range(len(models)))))
    for scope, idx in scopes:
        if not idx:
            continue
        for label, rows in results.items():
            sel = [rows[i] for i in idx]
            cells = [format(float(np.median([r[k] for r in sel])), f) for k, _, f in KEYS]
            worst = max(sel, key=lambda r: r["cd_j2j"])["cd_j2j"]
            ratio = max(r["joint_ratio"] for r in sel)
            over = sum(r["joint_ratio"] > 2 for r in sel)
            lines.append(f"| {scope}: {label} | {len(sel)} | " + " | ".join(cells)
                         + f" | {worst:.3f} | {ratio:.2f} | {over} |")
    return "\n".join(lines)


def run(folds: int = 5, data: str = DATA, placements=("rules", "even", "learned", "paper"),
        options=None, verbose: bool = True, return_skeletons: bool = False) -> tuple:
    """Measure the placements on every model; ``(models, results)``, each result a list of
    metric dicts in model order (and the skeletons and cache entries with
    ``return_skeletons``)."""
    models = model_list(data)
    entries = []
    clock = time.perf_counter()
    for k, (folder, name, _) in enumerate(models):
        entries.append(cached(data, folder, name))
        if verbose:
            print(f"\r  cache {k + 1}/{len(models)} {time.perf_counter() - clock:6.1f}s",
                  end="", file=sys.stderr, flush=True)
    if verbose:
        print(file=sys.stderr)
    results: dict = {}
    skeletons: dict = {}
    for label in placements:
        clock = time.perf_counter()
        if label == "paper":
            results[label] = [e["paper"] for e in entries]
            continue
        if label == "learned":
            skeletons[label] = crossvalidate(entries, [m[2] for m in models], folds, options)
        else:
            skeletons[label] = [skeleton_with(e, label, options) for e in entries]
        results[label] = [measure(s, e) for s, e in zip(skeletons[label], entries)]
        if verbose:
            print(f"  {label}: {time.perf_counter() - clock:.1f}s", file=sys.stderr)
    if return_skeletons:
        return models, results, skeletons, entries
    return models, results


def skin_table(data: str = DATA) -> str:
    """Median skin L1 (our default binding on the artist's skeleton, against the artist's
    weights) per folder and overall; no setting of the binding is chosen here (the default's
    exponent and diffusion were chosen on all 62: ``benchmarks/skin_crossval.py`` gives the
    cross-validated figures)."""
    from forcerig.evaluate import skin_l1
    from forcerig.io.reference import read_reference
    from forcerig.binding.skinning import bind

    models = model_list(data)
    values = []
    for folder, name, _ in models:
        entry = cached(data, folder, name)
        reference = read_reference(os.path.join(data, folder), name, allow_unweighted=True)
        field = entry["field"]
        binding = bind(field.model, reference.skeleton, grid=field.grid)
        values.append(skin_l1(binding.dense(reference.n_joints), reference.weights))
    lines = ["| folder | models | median skin L1 | max |", "|---|---:|---:|---:|"]
    for scope in FOLDERS + ("all",):
        v = [x for x, m in zip(values, models) if scope in ("all", m[0])]
        if v:
            lines.append(f"| {scope} | {len(v)} | {np.median(v):.3f} | {max(v):.3f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--data", default=DATA)
    parser.add_argument("--json", help="also write every model's figures here")
    parser.add_argument("--placements", nargs="*", default=["rules", "even", "learned", "paper"])
    parser.add_argument("--skin", action="store_true",
                        help="print the skin L1 of the default binding per folder instead")
    args = parser.parse_args(argv)
    if args.skin:
        print(skin_table(args.data))
        return 0
    models, results = run(args.folds, args.data, args.placements)
    print(f"{len(models)} models, {len({m[2] for m in models})} source packs, "
          f"{args.folds}-fold grouped cross-validation (learned); medians")
    print(table(results, models))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump({"models": [list(m) for m in models], "results": results}, handle,
                      indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
