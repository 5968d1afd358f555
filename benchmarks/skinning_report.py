"""Skin binding against artists' weights, on every rigged model of a folder.

For each model of a folder laid out like ``shared/data/rigged`` (``NAME.bind.obj``,
``NAME.joints.json``, ``NAME.skin.npz``), bind the mesh to the artist's own deforming skeleton
with every binding of :data:`forcerig.binding.skinning.BINDINGS` (each vertex on its own, no rigid
parts) and with the default options (``default``: the default binding with rigid parts), and
report the mean per-vertex L1
distance between our weight vector and the artist's (RigNet's metric: the sum over joints of
``|ours - artist|``, averaged over the vertices; 0 is identical, 2 is disjoint), then the
median and mean over the models, and how many models each binding is the best on. A second
table sweeps the shepard exponent p of the default binding. Every model is bound with the same
options: nothing is tuned per model.

Run::

    .venv/bin/python benchmarks/skinning_report.py [--data DIR] [--output report.md]

References
----------
.. [1] Xu, Zhou, Kalogerakis, Landreth, Singh. RigNet: Neural Rigging for Articulated
   Characters. SIGGRAPH 2020 (skinning L1 metric).
.. [2] Liu, Wu, Ma, Liang, Ouhyoung. Automatic Animation Skeleton Construction Using Repulsive
   Force Field. Pacific Graphics 2003, §3.4 (the ``rigid`` and ``smooth`` bindings).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

import forcerig
from forcerig.io.reference import list_references, read_reference
from forcerig.binding.skinning import (
    ALIASES,
    BINDINGS,
    DEFAULT_BINDING,
    DEFAULT_POWER,
    DEFAULT_RIGID_PARTS,
    bind,
)
from forcerig.voxels.voxelize import DEFAULT_VOXEL_SIZE, ThinPartWarning, voxelize

DEFAULT_DATA = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "rigged")
POWERS = (4.0, 8.0, 12.0, 16.0, 24.0, 32.0)


def l1(binding, reference) -> float:
    """Mean over vertices of the L1 distance between weight vectors."""
    ours = binding.dense(reference.n_joints)
    return float(np.abs(ours - reference.weights).sum(axis=1).mean())


def methods() -> list[str]:
    """Every binding once: the paper's by their short names, then the others."""
    return [m for m in BINDINGS if m not in ALIASES.values()]


def table(names, columns, rows, digits=3) -> list[str]:
    out = ["| model | " + " | ".join(columns) + " |", "|---|" + "---:|" * len(columns)]
    values = np.array([rows[n] for n in names])
    best = values.argmin(axis=1)
    for i, n in enumerate(names):
        cells = [
            (f"**{v:.{digits}f}**" if j == best[i] else f"{v:.{digits}f}")
            for j, v in enumerate(values[i])
        ]
        out.append(f"| {n} | " + " | ".join(cells) + " |")
    out.append("| **median** | " + " | ".join(f"{v:.{digits}f}" for v in np.median(values, axis=0)) + " |")
    out.append("| mean | " + " | ".join(f"{v:.{digits}f}" for v in values.mean(axis=0)) + " |")
    wins = np.bincount(best, minlength=len(columns))
    out.append("| best on | " + " | ".join(str(w) for w in wins) + " |")
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default=DEFAULT_DATA, help="folder of NAME.bind.obj/.joints.json/.skin.npz")
    parser.add_argument("--output", help="also write the Markdown report here")
    parser.add_argument("--no-sweep", action="store_true", help="skip the sweep of the shepard exponent")
    args = parser.parse_args(argv)

    names = list_references(args.data)
    if not names:
        print(f"no reference rigs in {args.data}", file=sys.stderr)
        return 1
    columns = methods() + ["default"]
    weighting, distance, target = DEFAULT_BINDING.split("-")
    rows, sweep, timing = {}, {}, {m: 0.0 for m in columns}
    for name in names:
        reference = read_reference(args.data, name)
        model = forcerig.load(reference.model_path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ThinPartWarning)
            grid = voxelize(model, DEFAULT_VOXEL_SIZE)
        row = []
        for method in columns:
            clock = time.perf_counter()
            if method == "default":
                binding = bind(model, reference.skeleton, grid=grid)
            else:
                binding = bind(model, reference.skeleton, method=method, grid=grid, rigid_parts=None)
            timing[method] += time.perf_counter() - clock
            row.append(l1(binding, reference))
        rows[name] = row
        if not args.no_sweep:
            sweep[name] = [
                l1(bind(model, reference.skeleton, method=DEFAULT_BINDING, grid=grid, power=p), reference)
                for p in POWERS
            ]
        print(f"{name}: " + " ".join(f"{v:.3f}" for v in row), file=sys.stderr, flush=True)

    lines = [
        "# Skin binding against artists' weights",
        "",
        f"Mean per-vertex L1 distance between our weights and the artist's (0 = identical, "
        f"2 = disjoint), binding each mesh to the artist's deforming skeleton; "
        f"{len(names)} models of `{os.path.basename(os.path.normpath(args.data))}`, voxel size "
        f"1/{round(1 / DEFAULT_VOXEL_SIZE)}, S = 4 joints per vertex, shepard p = "
        f"{DEFAULT_POWER:g}. `rigid` and `smooth` are the paper's (§3.4: straight-line distance "
        f"to joints). Every column binds each vertex on its own, but `default`: "
        f"`{DEFAULT_BINDING}` with rigid parts (share {DEFAULT_RIGID_PARTS:g}). "
        f"Best per model in bold.",
        "",
        *table(names, columns, rows),
        "",
        "Bind time per model, mean over models (s): "
        + ", ".join(f"{m} {timing[m] / len(names):.3f}" for m in columns),
    ]
    if sweep:
        lines += [
            "",
            f"## Shepard exponent p of the default (`{DEFAULT_BINDING}`, rigid parts)",
            "",
            *table(names, [f"p={p:g}" for p in POWERS], sweep),
        ]
    paper = columns.index("smooth")
    default = columns.index("default")
    better = sum(rows[n][default] < rows[n][paper] for n in names)
    lines += [
        "",
        f"The default (`{DEFAULT_BINDING}`, rigid parts) beats the paper's `smooth` on {better} of {len(names)} models; "
        f"median L1 {np.median([rows[n][default] for n in names]):.3f} against "
        f"{np.median([rows[n][paper] for n in names]):.3f}.",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.output:
        with open(args.output, "w", encoding="utf-8") as handle:
            handle.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
