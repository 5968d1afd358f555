"""Cross-validated skin weights on the 62 artist-rigged models: settings of the binding chosen
under grouped k-fold cross-validation by source pack.

    python benchmarks/skin_crossval.py                # the default binding's family (the table)
    python benchmarks/skin_crossval.py --grid small   # every weighting and distance (slow once)

Every model of ``../shared/data/rigged``, ``rigged_cc0`` and ``rigged_more`` is bound to the
artist's own deforming skeleton (as :func:`crossval.skin_table` and the quality report do) with
each candidate setting of :func:`forcerig.binding.skinning.bind`, and scored by the mean per-vertex L1
distance to the artist's weights (:func:`forcerig.evaluate.skin_l1`). The models are grouped by
source pack (:func:`crossval.source_packs`) into five folds (scikit-learn's ``GroupKFold``);
for each fold the setting with the lowest median L1 over the *other* folds' models is chosen
and scores the fold's models, so no model's figure comes from a setting chosen on it. The table
gives the medians of those out-of-fold figures per folder and overall (``chosen under CV``; and
the same with only the settings without diffusion), beside fixed bindings: the default, the
paper's ``smooth`` and the default before the diffusion. The settings searched by default
(``family``) are the default binding's: ``shepard-volume-bones`` with rigid parts, S = 4, the
exponent p in 8, 12, 16, 24 and the diffusion in None, 2, 4, 8, 16. The default options are
the setting this rule picks on all 62 (the first row of the last table).

Each model's mesh and voxel grid (at the default voxel size, as in a rig) is cached in
``out/skin_cv/`` and every (model, setting) L1 in ``out/skin_cv/l1.json``, keyed by
:data:`VERSION` (bump it when the binding's code changes).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import pickle
import sys
import time
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import crossval  # noqa: E402

CACHE = os.path.normpath(os.path.join(HERE, "..", "out", "skin_cv"))
VERSION = "2"
#: The version of the diffusion's code (:mod:`forcerig.binding.bone_heat`), in the keys of the settings
#: that use it.
DIFFUSION_VERSION = "3"


def setting_key(setting: dict) -> str:
    """The setting as text; ``{}`` (the defaults) names the defaults it stands for."""
    if not setting:
        from forcerig.binding import skinning

        return (f"defaults:{skinning.DEFAULT_BINDING},p={skinning.DEFAULT_POWER},"
                f"diffusion={skinning.DEFAULT_DIFFUSION},parts={skinning.DEFAULT_RIGID_PARTS},"
                f"s={skinning.DEFAULT_JOINTS_PER_VERTEX}")
    return ",".join(f"{k}={setting[k]}" for k in sorted(setting))


def candidate_settings(which: str) -> list:
    """The settings searched: ``family`` (the default binding's exponent and diffusion),
    ``small`` (bones targets, S = 4, the weightings that can win) or
    ``all`` (every binding, S = 2, 3, 4)."""
    from forcerig.core.defaults import DISTANCES, TARGETS, WEIGHTINGS

    if which == "family":
        # Today's binding (shepard-volume-bones, rigid parts), its exponent and the diffusion
        # along the surface free.
        return [{"method": "shepard-volume-bones", "rigid_parts": 0.5, "diffusion": diffusion,
                 "joints_per_vertex": 4, "power": p}
                for diffusion in DIFFUSIONS for p in POWERS[1:-1]]
    out = []
    small = which == "small"
    for weighting, distance, target in itertools.product(WEIGHTINGS, DISTANCES, TARGETS):
        method = f"{weighting}-{distance}-{target}"
        if small and (target == "joints" or weighting == "smooth"):
            continue
        for rigid_parts, diffusion in itertools.product((None, 0.5), DIFFUSIONS):
            base = {"method": method, "rigid_parts": rigid_parts, "diffusion": diffusion}
            if weighting == "rigid":
                if diffusion is None:
                    out.append(base)
                for s in () if diffusion is None else (4,) if small else (2, 4):
                    out.append({**base, "joints_per_vertex": s})
                continue
            for s in (4,) if small else (2, 3, 4):
                if weighting == "shepard":
                    for p in POWERS[1:-1] if small else POWERS:
                        out.append({**base, "joints_per_vertex": s, "power": p})
                else:
                    out.append({**base, "joints_per_vertex": s})
    return out


#: Shepard exponents and diffusion contacts searched.
POWERS = (4.0, 8.0, 12.0, 16.0, 24.0, 32.0)
DIFFUSIONS = (None, 2.0, 4.0, 8.0, 16.0)


def load_case(data: str, folder: str, name: str) -> dict:
    """Mesh, grid and artist rig of one model, from ``out/skin_cv`` or made and stored."""
    os.makedirs(CACHE, exist_ok=True)
    path = os.path.join(CACHE, f"{folder}__{name}.pkl")
    if os.path.exists(path):
        with open(path, "rb") as handle:
            return pickle.load(handle)
    import forcerig
    from forcerig.core.defaults import DEFAULT_VOXEL_SIZE
    from forcerig.io.reference import read_reference
    from forcerig.voxels.voxelize import voxelize

    reference = read_reference(os.path.join(data, folder), name, allow_unweighted=True)
    model = forcerig.load(reference.model_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        grid = voxelize(model, DEFAULT_VOXEL_SIZE)
    case = {"model": model, "grid": grid, "skeleton": reference.skeleton,
            "weights": reference.weights, "n_joints": reference.n_joints}
    tmp = path + ".tmp"
    with open(tmp, "wb") as handle:
        pickle.dump(case, handle, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)
    return case


def score(case: dict, setting: dict) -> tuple:
    """(L1, bind seconds) of one setting on one model."""
    from forcerig.evaluate import skin_l1
    from forcerig.binding.skinning import bind

    clock = time.perf_counter()
    binding = bind(case["model"], case["skeleton"], grid=case["grid"], **setting)
    seconds = time.perf_counter() - clock
    return skin_l1(binding.dense(case["n_joints"]), case["weights"]), seconds


def scores(models: list, settings: list, data: str, verbose: bool = True) -> np.ndarray:
    """``(n_settings, n_models)`` L1, cached in ``out/skin_cv/l1.json``."""
    os.makedirs(CACHE, exist_ok=True)
    path = os.path.join(CACHE, "l1.json")
    store = {}
    if os.path.exists(path):
        with open(path, encoding="utf-8") as handle:
            store = json.load(handle)
    out = np.empty((len(settings), len(models)))
    dirty = 0
    clock = time.perf_counter()
    for m, (folder, name, _) in enumerate(models):
        case = None
        for s, setting in enumerate(settings):
            version = VERSION if setting.get("diffusion", "auto") is None else DIFFUSION_VERSION
            key = f"{version}|{folder}/{name}|{setting_key(setting)}"
            if key not in store:
                case = case or load_case(data, folder, name)
                store[key] = score(case, setting)[0]
                dirty += 1
            out[s, m] = store[key]
        if verbose:
            print(f"\r  {m + 1}/{len(models)} {time.perf_counter() - clock:6.1f}s", end="",
                  file=sys.stderr, flush=True)
        if dirty > 200:
            _write(path, store)
            dirty = 0
    if verbose:
        print(file=sys.stderr)
    _write(path, store)
    return out


def _write(path, store):
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as handle:
        json.dump(store, handle)
    os.replace(tmp, path)


def crossvalidate(values: np.ndarray, groups: list, folds: int = 5) -> tuple:
    """Out-of-fold L1 per model and the setting index chosen for each fold (lowest median
    over the training folds; ties to the earlier setting)."""
    from sklearn.model_selection import GroupKFold

    out = np.empty(values.shape[1])
    chosen = []
    splitter = GroupKFold(n_splits=folds)
    for train, test in splitter.split(np.zeros(values.shape[1]), groups=groups):
        best = int(np.argmin(np.median(values[:, train], axis=1)))
        chosen.append(best)
        out[test] = values[best, test]
    return out, chosen


def table(rows: dict, models: list) -> str:
    folders = crossval.FOLDERS + ("all",)
    lines = ["| binding | " + " | ".join(f"{f} ({sum(f in ('all', m[0]) for m in models)})"
                                         for f in folders) + " |",
             "|---|" + "---:|" * len(folders)]
    for label, v in rows.items():
        cells = [f"{np.median([x for x, m in zip(v, models) if f in ('all', m[0])]):.3f}"
                 for f in folders]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default=crossval.DATA)
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--grid", choices=("family", "small", "all"), default="family",
                        help="the candidate settings searched under cross-validation")
    parser.add_argument("--top", type=int, default=12,
                        help="also list this many settings by median L1 over all 62 "
                             "(not cross-validated: for reading only)")
    args = parser.parse_args(argv)
    models = crossval.model_list(args.data)
    if not models:
        print(f"no rigged models under {args.data}", file=sys.stderr)
        return 1
    settings = candidate_settings(args.grid)
    before = {"method": "shepard-volume-bones", "rigid_parts": 0.5, "diffusion": None,
              "joints_per_vertex": 4, "power": 16.0}
    fixed = [{}, {"method": "smooth"}, before]
    values = scores(models, fixed + settings, args.data)
    groups = [m[2] for m in models]
    cv, chosen = crossvalidate(values[len(fixed):], groups, args.folds)
    rows = {"default binding (fixed)": values[0], "paper smooth (fixed)": values[1],
            "shepard-volume-bones p=16, no diffusion (fixed; the default before)": values[2]}
    plain = [i for i, x in enumerate(settings) if x.get("diffusion") is None]
    if plain and len(plain) < len(settings):
        rows["the settings without diffusion, chosen under CV"] = crossvalidate(
            values[len(fixed):][plain], groups, args.folds)[0]
    rows["chosen under CV"] = cv
    print(f"{len(models)} models, {len(set(groups))} source packs, {args.folds}-fold grouped "
          f"cross-validation over {len(settings)} settings ({args.grid}); median skin L1 "
          f"(artist's skeleton)")
    print(table(rows, models))
    print("\nchosen per fold: " + "; ".join(setting_key(settings[c]) for c in chosen))
    order = np.argsort(np.median(values[len(fixed):], axis=1), kind="stable")[:args.top]
    print("\nsettings by median over all 62 (not cross-validated):")
    print(table({setting_key(settings[i]): values[len(fixed) + i] for i in order}, models))
    return 0


if __name__ == "__main__":
    sys.exit(main())
