"""The rigged models of ``../shared/data`` for the body stage's training and scoring.

    python benchmarks/body_data.py            # build the cache ($TMPDIR/forcerig_body_cache/), one line a model

Every artist-rigged model (``rigged``, ``rigged_cc0``, ``rigged_more``, ``rigged_named``) is
rigged once up to its skeleton at the library's defaults (:func:`rules_rig`:
the force field and today's rules skeleton, stages 1-13); that part is cached in ``$TMPDIR/forcerig_body_cache/`` (or
``$FORCERIG_BODY_CACHE``; one pickle per model, rebuilt when missing), so the body stage is measured by re-running it alone.
Each model's body plan and source pack come from ``benchmarks/body_plans.json`` (the kinds of
each folder's ``SOURCES.md``).
"""

from __future__ import annotations

import json
import os
import pickle
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
DATA = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data"))
FOLDERS = ("rigged", "rigged_cc0", "rigged_more", "rigged_named")
CACHE = os.environ.get("FORCERIG_BODY_CACHE",
                       os.path.join(tempfile.gettempdir(), "forcerig_body_cache"))
#: 2: the skeleton is the curve skeleton of stages 1-13 (version 1 held ``skeleton_with``'s,
#: which the body stage had already placed once ``--body auto`` became the default).
CACHE_VERSION = 2
PLANS = os.path.join(HERE, "body_plans.json")


def model_list(data: str = DATA) -> list:
    """``(folder, name, pack, plan)`` of every rigged model, in folder then name order: the
    pack as ``benchmarks/crossval.py`` defines it (:func:`crossval.source_packs`), the plan from
    ``benchmarks/body_plans.json``."""
    from crossval import source_packs
    from forcerig.io.reference import list_references

    with open(PLANS, encoding="utf-8") as handle:
        known = json.load(handle)["models"]
    out = []
    for folder in FOLDERS:
        directory = os.path.join(data, folder)
        if not os.path.isdir(directory):
            continue
        packs = source_packs(directory)
        for name in list_references(directory):
            entry = known.get(f"{folder}/{name}", {})
            out.append((folder, name, packs.get(name, f"{folder}/{name}"),
                        entry.get("plan", "generic")))
    return out


def rules_rig(model) -> tuple:
    """``(field, skeleton)`` of ``model`` at the library's defaults: the force field and the
    curve skeleton of stages 1-13 (today's rules, before the body stage places anything: what
    :func:`forcerig.pipeline.know_body` is given inside ``rig()``)."""
    from forcerig.pipeline import field_with, make_options, skeletonize

    options = make_options()
    field = field_with(model, options)
    return field, skeletonize(field, options.skeleton)


def cached(folder: str, name: str, data: str = DATA) -> dict:
    """The expensive part of one model, from the cache or computed and stored:
    ``field``, ``skeleton`` (today's rules), ``reference`` (the artist's deforming skeleton),
    ``names`` (the artist's), ``vertices``, ``faces``, ``diameter``."""
    os.makedirs(CACHE, exist_ok=True)
    path = os.path.join(CACHE, f"{folder}__{name}.pkl")
    if os.path.exists(path):
        with open(path, "rb") as handle:
            entry = pickle.load(handle)
        if entry.get("version") == CACHE_VERSION:
            return entry
    from forcerig.evaluate import local_shape_diameter
    from forcerig.io.model import load
    from forcerig.io.reference import read_reference

    reference = read_reference(os.path.join(data, folder), name, allow_unweighted=True)
    model = load(reference.model_path)
    made = rules_rig(model)
    vertices = np.asarray(model.input_vertices, dtype=np.float64)
    faces = np.asarray(model.input_faces, dtype=np.int64)
    ref = reference.skeleton
    diameter = local_shape_diameter(np.asarray(ref.positions), vertices, faces)
    entry = {"version": CACHE_VERSION, "field": made[0], "skeleton": made[1],
             "reference": ref, "names": tuple(reference.names), "vertices": vertices,
             "faces": faces, "diameter": diameter}
    tmp = path + ".tmp"
    with open(tmp, "wb") as handle:
        pickle.dump(entry, handle, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)
    return entry


def entries(models=None, verbose: bool = True) -> list:
    """The cached entries of ``models`` (default: all), in order."""
    models = models if models is not None else model_list()
    out = []
    clock = time.perf_counter()
    for k, (folder, name, _, _) in enumerate(models):
        out.append(cached(folder, name))
        if verbose:
            print(f"\r  cache {k + 1}/{len(models)} {time.perf_counter() - clock:6.1f}s",
                  end="", file=sys.stderr, flush=True)
    if verbose:
        print(file=sys.stderr)
    return out


if __name__ == "__main__":
    for folder, name, pack, plan in model_list():
        clock = time.perf_counter()
        cached(folder, name)
        print(f"{folder:<12} {name:<32} {plan:<12} {time.perf_counter() - clock:6.1f}s",
              flush=True)
