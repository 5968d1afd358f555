"""What each hand-written stand-in saves inside a whole rig, against the library call (issue 14).

Run:  .venv/bin/python benchmarks/bench_standins.py [--repeats 5] [--models a.obj,b.ply]

For every model of ``benchmarks/bench_speed.py`` it rigs once warm (the smallest of
``--repeats`` timed rigs is the whole rig), then rigs once more with every stand-in's call site
wrapped so that each call's arguments are recorded, and replays the recorded calls through the
stand-in and through the library call (the smallest of ``--repeats`` replays of each). It
prints, per stand-in, the two times summed over the rig, their difference as a share of the
whole rig (positive: the stand-in saves that much), and whether the two answers agree.

The issue's rule: a stand-in stays only if it saves at least 2% of a whole rig on these meshes
(its summed saving over the summed rig time of the ten models). The stand-ins replaced by their
library call are listed as such; this script at commit cc5b417 measured them (RESULTS.md).

Three stand-ins are measured differently: the Embree layer (the force field's ray queries of a
rig, replayed through the ctypes layer and through embreex's ``scene.run``), the OBJ reader
(``forcerig.io.objtext`` against ``trimesh.load``, plus trimesh's import, which a rig of a plain
OBJ does not otherwise pay) and ``stable_order`` (called inside numba kernels, so what it saves
is measured as the compile time of ``np.argsort(kind="stable")`` in a numba kernel on a first
run, the one thing it was written for, and the enclosing kernels' whole time bounds its share
of a warm rig). The models are read from ../shared/data/meshes; without it the script says so
and stops.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "..", "shared", "data", "meshes")
sys.path.insert(0, HERE)
from bench_speed import MODELS  # noqa: E402


# --- the library calls ------------------------------------------------------------------------

def lib_merge_rows(rows):
    _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    return first[order], rank[inverse.ravel()]


def _trimesh_of(faces, n_vertices):
    import trimesh

    return trimesh.Trimesh(np.zeros((n_vertices, 3)), np.asarray(faces), process=False,
                           validate=False)


def lib_closed_and_consistent(faces, n_vertices):
    mesh = _trimesh_of(faces, n_vertices)
    return bool(mesh.is_watertight and mesh.is_winding_consistent)


def lib_winding_consistent(faces, n_vertices, edges=None):
    return bool(_trimesh_of(faces, n_vertices).is_winding_consistent)


# --- the stand-ins: where each lives, the modules that call it, its library call -------------

#: The stand-ins kept: (name, defining module, attribute, calling modules ("module" or
#: "module:local name"), library call, library named). A library call of None times the whole
#: function (no library call has its signature).
STANDINS = [
    ("merge_rows", "forcerig.geometry.topology", "merge_rows", ["forcerig.io.model"], lib_merge_rows,
     "np.unique(axis=0, return_index, return_inverse)"),
    ("closed_and_consistent (voxelize)", "forcerig.voxels.voxelize", "closed_and_consistent",
     ["forcerig.voxels.voxelize", "forcerig.voxels.refine"], lib_closed_and_consistent,
     "trimesh is_watertight and is_winding_consistent"),
    ("_winding_consistent (topology)", "forcerig.geometry.topology", "_winding_consistent",
     ["forcerig.geometry.topology"], lib_winding_consistent, "trimesh is_winding_consistent"),
    # The loops' spanning forest and bridges were union-finds; the whole functions' time
    # now (scipy) against before bounds what the stand-ins saved.
    ("select_loops (whole; spanning forest)", "forcerig.skeleton.loops", "select_loops",
     ["forcerig.skeleton.steps"], None, "scipy minimum_spanning_tree"),
    ("_cycle_chains (whole; bridges)", "forcerig.skeleton.loops", "_cycle_chains",
     ["forcerig.skeleton.loops"], None, "scipy connected_components"),
]

#: The stand-ins replaced by their library call (commit 557deee): this script at commit
#: cc5b417 measured them against it (benchmarks/RESULTS.md has its output).
REPLACED = [
    ("link_components (face parts)", "scipy connected_components"),
    ("link_parts (skeleton graph parts)", "scipy connected_components"),
    ("_runs (free-point parts)", "scipy connected_components"),
    ("thinning.label (flood fill)", "scipy ndimage.label"),
    ("unique_rows", "np.unique(axis=0)"),
    ("voxel_indices", "np.argwhere"),
    ("argwhere32", "np.argwhere(...).astype(int32)"),
    ("_row_quantiles", "np.quantile(axis=1)"),
    ("_closed_parts (voxelize), _consistently_closed (force)",
     "one numpy topology.closed_parts"),
]


def _copy(value):
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, tuple):
        return tuple(_copy(v) for v in value)
    return value


class Recorder:
    """Wraps a stand-in at its call sites and keeps the arguments of each outermost call."""

    depth = 0  # shared: a stand-in called inside another is the outer one's time

    def __init__(self, original):
        self.original = original
        self.calls = []

    def __call__(self, *args, **kwargs):
        if Recorder.depth == 0:
            self.calls.append((_copy(args), _copy(kwargs)))
        Recorder.depth += 1
        try:
            return self.original(*args, **kwargs)
        finally:
            Recorder.depth -= 1


@contextlib.contextmanager
def recording(present):
    patched = []
    recorders = {}
    for name, module, attribute, callers, _, _ in present:
        original = getattr(importlib.import_module(module), attribute)
        recorder = recorders[name] = Recorder(original)
        for caller in callers:
            caller, _, alias = caller.partition(":")
            caller_module = importlib.import_module(caller)
            alias = alias or attribute
            if getattr(caller_module, alias, None) is original:
                patched.append((caller_module, alias, original))
                setattr(caller_module, alias, recorder)
    try:
        yield recorders
    finally:
        for caller_module, attribute, original in patched:
            setattr(caller_module, attribute, original)


def replay(function, calls, repeats):
    """Smallest over ``repeats`` of the seconds all ``calls`` take, and the last answers."""
    best, answers = np.inf, None
    for _ in range(repeats):
        answers = []
        clock = time.perf_counter()
        for args, kwargs in calls:
            answers.append(function(*args, **kwargs))
        best = min(best, time.perf_counter() - clock)
    return best, answers


def same(a, b):
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and np.array_equal(a, b)
    return a == b


def whole_rig(path, repeats):
    import forcerig

    forcerig.rig(path, allow_single_joint=True)
    best = np.inf
    for _ in range(repeats):
        clock = time.perf_counter()
        forcerig.rig(path, allow_single_joint=True)
        best = min(best, time.perf_counter() - clock)
    return best


def measure_model(path, present, repeats):
    import forcerig

    rig_seconds = whole_rig(path, repeats)
    with recording(present) as recorders:
        forcerig.rig(path, allow_single_joint=True)
    rows = {}
    for name, module, attribute, _, library, _ in present:
        calls = recorders[name].calls
        ours, our_answers = replay(recorders[name].original, calls, repeats)
        if library is None:
            rows[name] = (len(calls), ours, np.nan, True)
            continue
        theirs, their_answers = replay(library, calls, repeats)
        rows[name] = (len(calls), ours, theirs,
                      all(same(a, b) for a, b in zip(our_answers, their_answers)))
    return rig_seconds, rows


# --- the Embree layer --------------------------------------------------------------------------

def measure_embree(path, repeats):
    """Force-field ray queries of one rig through the ctypes layer and through embreex."""
    import forcerig
    from forcerig.field.rays import embree

    queries = []
    original = embree.EmbreeScene

    class Recording(original):
        def distances(self, origins, directions):
            queries.append(("distances", origins.copy(), directions.copy()))
            return super().distances(origins, directions)

        def first_hit(self, origins, directions):
            queries.append(("first_hit", origins.copy(), directions.copy()))
            return super().first_hit(origins, directions)

    embree.EmbreeScene = Recording
    try:
        result = forcerig.rig(path, allow_single_joint=True)
    finally:
        embree.EmbreeScene = original
    model = result.model
    wall = {"ctypes": np.inf, "embreex": np.inf}
    cpu = dict(wall)
    answers = {}
    saved = list(embree._LIBRARY)
    try:
        for repeat in range(repeats):
            # Alternate which layer goes first, so that a change of load falls on both.
            for layer in (("ctypes", "embreex") if repeat % 2 == 0 else ("embreex", "ctypes")):
                embree._LIBRARY[:] = saved if layer == "ctypes" else [None]
                clock, cpu_clock = time.perf_counter(), time.process_time()
                scene = embree.EmbreeScene(model.vertices, model.faces)
                answers[layer] = [getattr(scene, kind)(o, d) for kind, o, d in queries]
                wall[layer] = min(wall[layer], time.perf_counter() - clock)
                cpu[layer] = min(cpu[layer], time.process_time() - cpu_clock)
                del scene
    finally:
        embree._LIBRARY[:] = saved
    agree = same(answers["ctypes"], answers["embreex"])
    rays = sum(len(o) for _, o, _ in queries)
    return wall["ctypes"], wall["embreex"], cpu["ctypes"], cpu["embreex"], agree, rays


# --- the OBJ reader ---------------------------------------------------------------------------

def measure_obj(path, repeats):
    """Seconds to read one OBJ file with forcerig's reader and with trimesh's loader."""
    import trimesh

    from forcerig.io.objtext import plain_obj_arrays

    data = open(path, "rb").read()
    ours = theirs = np.inf
    for _ in range(repeats):
        clock = time.perf_counter()
        plain = plain_obj_arrays(data)
        ours = min(ours, time.perf_counter() - clock)
        clock = time.perf_counter()
        loaded = trimesh.load(path, process=False, maintain_order=True)
        theirs = min(theirs, time.perf_counter() - clock)
    agree = plain is not None and np.array_equal(plain[0], loaded.vertices) and \
        np.array_equal(plain[1], loaded.faces)
    return ours, theirs, agree


def trimesh_import_seconds(repeats):
    """Seconds ``import trimesh`` adds to a fresh interpreter (smallest of ``repeats``)."""
    code = ("import time, numpy, scipy.sparse; t = time.perf_counter(); import trimesh; "
            "print(time.perf_counter() - t)")
    return min(float(subprocess.run([sys.executable, "-c", code], capture_output=True,
                                    text=True, check=True).stdout) for _ in range(repeats))


# --- stable_order: compile time of the numba sort it stands in for -----------------------------

_COMPILE_PROBE = """
import time, numba, numpy as np
numba.njit(lambda x: x + 1)(1)  # numba's own start-up, not counted
keys = np.arange(10, dtype=np.int64)
clock = time.perf_counter()
numba.njit({body})(keys)
print(time.perf_counter() - clock)
"""


def compile_seconds(repeats):
    from forcerig.core.kernels import stable_order

    ours = stable_order.py_func
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp)
        for name, body in (("argsort", 'lambda k: np.argsort(k, kind="mergesort")'),
                           ("stable_order", "stable_order")):
            code = _COMPILE_PROBE.format(body=body)
            if name == "stable_order":
                code = code.replace("import time, numba, numpy as np",
                                    "import time, numba, numpy as np\n"
                                    "from forcerig.core.kernels import stable_order as _s\n"
                                    "stable_order = _s.py_func")
            results[name] = min(float(subprocess.run(
                [sys.executable, "-c", code], capture_output=True, text=True, check=True,
                env=env).stdout.split()[-1]) for _ in range(repeats))
    del ours
    return results["stable_order"], results["argsort"]


def cold_rig_seconds(path):
    """Seconds of one rig in a fresh process with an empty numba cache (the first run ever)."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp)
        code = ("import time, forcerig; t = time.perf_counter(); "
                f"forcerig.rig({path!r}); print(time.perf_counter() - t)")
        return float(subprocess.run([sys.executable, "-c", code], capture_output=True,
                                    text=True, check=True, env=env).stdout.split()[-1])


# --- the report -------------------------------------------------------------------------------

def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--models", default=",".join(MODELS))
    parser.add_argument("--skip-cold", action="store_true",
                        help="skip the first-run compile probes (about a minute)")
    parser.add_argument("--only", default="",
                        help="comma-separated stand-in names (their first word) to measure; "
                             "skips the Embree, OBJ and compile parts")
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # the rigs' own warnings (bones outside) are not measured
    if not os.path.isdir(DATA):
        print(f"bench_standins: {os.path.relpath(DATA)} is absent; nothing to measure")
        return
    models = [m for m in args.models.split(",") if os.path.exists(os.path.join(DATA, m))]
    only = [name for name in args.only.split(",") if name]
    present = [entry for entry in STANDINS if not only or entry[0].split()[0] in only]
    load = os.getloadavg()
    print(f"# stand-ins against library calls, {len(models)} models, smallest of "
          f"{args.repeats}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
          f"load average {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f}\n")

    totals = {entry[0]: [0, 0.0, 0.0, True, 0.0] for entry in present}
    rig_total = 0.0
    rig_seconds = {}
    print("| model | whole rig s |\n|---|---|")
    for model in models:
        path = os.path.join(DATA, model)
        seconds, rows = measure_model(path, present, args.repeats)
        rig_seconds[model] = seconds
        rig_total += seconds
        for name, (calls, ours, theirs, agree) in rows.items():
            total = totals[name]
            total[0] += calls
            total[1] += ours
            total[2] += theirs
            total[3] &= agree
            if not np.isnan(theirs):
                total[4] = max(total[4], (theirs - ours) / seconds)
        print(f"| {model} | {seconds:.3f} |")
    print(f"| all | {rig_total:.3f} |\n")

    print("| stand-in | library | calls | stand-in s | library s | saves, % of rigs | "
          "largest on one model | same answers | rule |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, _, _, _, function, library in present:
        calls, ours, theirs, agree, worst = totals[name]
        if function is None:
            print(f"| {name} | {library} | {calls} | {ours:.4f} (whole function) | | "
                  f"at most {ours / rig_total:.2%} | | | |")
            continue
        share = (theirs - ours) / rig_total
        rule = "keep" if share >= 0.02 else "replace"
        print(f"| {name} | {library} | {calls} | {ours:.4f} | {theirs:.4f} | {share:+.2%} | "
              f"{worst:+.2%} | {'yes' if agree else 'NO'} | {rule} |")
    for name, library in REPLACED:
        print(f"| {name} | {library} | | | | | | | replaced (figures in RESULTS.md) |")

    if only:
        return
    print("\n| Embree layer (force-field queries of a rig) | rays | ctypes s | embreex s | "
          "saves, % of the rig | ctypes CPU s | embreex CPU s | same answers |\n"
          "|---|---|---|---|---|---|---|---|")
    sums = np.zeros(4)
    for model in models:
        *seconds, agree, rays = measure_embree(os.path.join(DATA, model), args.repeats)
        sums += seconds
        ours, theirs, our_cpu, their_cpu = seconds
        print(f"| {model} | {rays} | {ours:.3f} | {theirs:.3f} | "
              f"{(theirs - ours) / rig_seconds[model]:+.1%} | {our_cpu:.3f} | {their_cpu:.3f} | "
              f"{'yes' if agree else 'NO'} |")
    print(f"| all | | {sums[0]:.3f} | {sums[1]:.3f} | {(sums[1] - sums[0]) / rig_total:+.1%} | "
          f"{sums[2]:.3f} | {sums[3]:.3f} | |")

    obj_models = [m for m in models if m.endswith(".obj")]
    imported = trimesh_import_seconds(args.repeats)
    print(f"\n| OBJ reader | objtext s | trimesh.load s | + import trimesh ({imported:.2f} s), "
          "% of the rig | same arrays |\n|---|---|---|---|---|")
    for model in obj_models:
        ours, theirs, agree = measure_obj(os.path.join(DATA, model), args.repeats)
        if not agree and ours < 1e-3:
            print(f"| {model} | not plain OBJ: trimesh reads it in forcerig too | | | |")
            continue
        print(f"| {model} | {ours:.3f} | {theirs:.3f} | "
              f"{(theirs + imported - ours) / rig_seconds[model]:+.0%} | "
              f"{'yes' if agree else 'NO'} |")

    if not args.skip_cold:
        ours, theirs = compile_seconds(max(1, min(args.repeats, 3)))
        first = cold_rig_seconds(os.path.join(DATA, "homer.obj"))
        print(f"\nstable_order: compiling it takes {ours:.2f} s, np.argsort(kind='mergesort') "
              f"in numba {theirs:.2f} s; the first rig ever (homer.obj, empty cache) "
              f"{first:.1f} s: it saves {(theirs - ours) / first:+.1%} of a first run. "
              "Warm, it runs inside the thinning and edge-pair kernels only.")
    load = os.getloadavg()
    print(f"\nload average at the end {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f}")


if __name__ == "__main__":
    main()
