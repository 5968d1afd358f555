"""Files and data sets: a rig file against a reference file, and every model of a data set
rigged and measured, with its statistics and quality goals (written out by :mod:`.report`)."""

from __future__ import annotations

import json
import numpy as np
import os

from ..core.jsonable import options_to_dict
from .metrics import DEFAULT_MAX_ANGLE, DEFAULT_N_POSES, PAPER_BINDING
from .references import read_reference_file, read_rig_file
from .report import format_report
from .rigs import METRICS, evaluate_rig, skin_on_reference
from .skin import skin_l1


def evaluate_files(predicted_path, reference_path, *, mesh=None, **options) -> dict:
    """Compare a rig file with a reference rig file of the same mesh.

    Parameters
    ----------
    predicted_path : str
        Our rig: ``.glb``, RigNet ``.txt`` (its mesh: ``mesh``, or ``NAME.obj`` beside
        ``NAME_rig.txt``), or a skeleton ``.json`` (skeleton metrics only).
    reference_path : str
        The reference: a shared-data ``NAME.joints.json``, a ``.glb`` or RigNet ``.txt``.
    mesh : str or Model, optional
        The mesh both belong to; default the reference's.
    **options
        Passed to :func:`evaluate_rig` (``tolerance``, ``n_poses``, ``max_angle``, ``seed``).

    Returns
    -------
    dict
        :func:`evaluate_rig`'s metrics. The skinning metrics are there when the predicted rig
        is bound to the reference's own skeleton (e.g. made by ``forcerig bind --skeleton``).
    """
    from ..io.model import load

    model = load(mesh) if mesh is not None else None
    reference, reference_model = read_reference_file(reference_path, mesh=model)
    model = model or reference_model
    if os.fspath(predicted_path).lower().endswith(".json"):
        from ..export.skeleton_json import read_skeleton_json

        return evaluate_rig(read_skeleton_json(predicted_path), reference, model, **options)
    predicted = read_rig_file(predicted_path, mesh=model)
    skin = skin_on_reference(predicted.skeleton, predicted.binding, reference)
    return evaluate_rig(predicted.skeleton, reference, model, skin=skin, **options)


#: Quality goals on artists' rigs: (description, statistic, metric, test).
TARGETS = (
    ("median CD-J2J <= 0.035", "median", "cd_j2j", lambda v: v <= 0.035),
    ("median CD-B2B <= 0.018", "median", "cd_b2b", lambda v: v <= 0.018),
    ("no model CD-J2J above 0.08", "max", "cd_j2j", lambda v: v <= 0.08),
    ("median joint precision >= 0.6", "median", "joint_precision", lambda v: v >= 0.6),
    ("median joint recall >= 0.65", "median", "joint_recall", lambda v: v >= 0.65),
    ("median joint ratio in [0.7, 1.4]", "median", "joint_ratio", lambda v: 0.7 <= v <= 1.4),
    ("no model joint ratio above 2.5", "max", "joint_ratio", lambda v: v <= 2.5),
    ("median skin L1 <= 0.55", "median", "skin_l1", lambda v: v <= 0.55),
)


def _statistics(rows: dict) -> dict:
    good = [r for r in rows.values() if "error" not in r]
    keys = [k for k in list(METRICS) + ["skin_l1_paper", "seconds"]
            if good and all(k in r for r in good)]
    out = {}
    for name, fn in (("mean", np.mean), ("median", np.median), ("max", np.max)):
        out[name] = {k: float(fn([r[k] for r in good])) for k in keys}
    return out


def _targets(stats: dict, rows: dict) -> list:
    out = []
    for text, statistic, key, test in TARGETS:
        value = stats.get(statistic, {}).get(key)
        out.append({"target": text, "value": value,
                    "met": None if value is None else bool(test(value))})
    good = [r for r in rows.values() if "skin_l1" in r and "skin_l1_paper" in r]
    if good:
        better = sum(r["skin_l1"] < r["skin_l1_paper"] for r in good)
        out.append({"target": "skin L1 below the paper's binding on most models",
                    "value": f"{better} of {len(good)}", "met": better > len(good) / 2})
    return out


def _as_given(directory: str) -> str:
    """The data folder as the report names it: relative to the current folder when inside it,
    so that a report never holds an absolute folder of the machine that made it."""
    if os.path.isabs(directory):
        relative = os.path.relpath(directory)
        if not relative.startswith(os.pardir):
            return relative
    return directory


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def evaluate_dataset(directory, output_dir, *, names=None, progress=None, rig_function=None,
                     pictures: bool = True, baseline_binding: str | None = PAPER_BINDING,
                     tolerance_factor: float = 1.0, n_poses: int = DEFAULT_N_POSES,
                     max_angle: float = DEFAULT_MAX_ANGLE, seed: int = 0,
                     **rig_options) -> dict:
    """Rig every model of a folder of artist rigs and measure each against its artist's rig.

    For every model ``NAME`` of ``directory`` (laid out like the shared rigged data, see
    :mod:`forcerig.io.reference`): the mesh ``NAME.bind.obj`` is rigged with
    ``forcerig.rig(mesh, **rig_options)``; its skeleton is compared with the artist's deforming
    joints (:func:`evaluate_skeleton`); the rig's binding method is run again on the artist's
    skeleton (:func:`forcerig.binding.skinning.bind`) and compared with the artist's weights
    (:func:`evaluate_skinning`), as is the paper's binding (``baseline_binding``) for
    comparison. Writes to ``output_dir``:

    ``report.md``
        One row per model, then the mean and the median, and the quality goals.
    ``report.json``
        The same numbers, with the options.
    ``NAME.png``
        Our skeleton (red) and the artist's (blue) over the mesh from the front and the side.

    A model whose rigging fails is reported with its error and left out of the statistics.

    Parameters
    ----------
    directory : str or os.PathLike
    output_dir : str or os.PathLike
        Created if missing.
    names : sequence of str, optional
        Models to run; default all (:func:`forcerig.io.reference.list_references`).
    progress : callable, optional
        ``progress(name, done, total)``: ``(NAME, 0, 1)`` before a model, ``(NAME, 1, 1)`` after.
    rig_function : callable, optional
        ``rig_function(model, **rig_options) -> Rig``; default :func:`forcerig.rig`. Another
        rigger can be measured the same way.
    pictures : bool
        Write the pictures.
    baseline_binding : str or None
        Binding also run on the artist skeleton for the ``skin_l1_paper`` column.
    tolerance_factor : float
        Multiplies the joint matching tolerance (see :func:`evaluate_skeleton`).
    n_poses, max_angle, seed
        Random poses of the deformation error.
    **rig_options
        Options of :func:`forcerig.rig` (``voxel_size``, ``method``, ``binding``, ...).

    Returns
    -------
    dict
        What ``report.json`` holds: ``dataset``, ``options``, ``models`` (name to metrics,
        ``seconds`` of rigging, ``picture``; or ``error``), ``statistics`` (``mean``,
        ``median``, ``max``), ``targets``.
    """
    import time

    from ..core.errors import ForcerigError
    from ..io.model import load
    from ..io.reference import list_references, read_reference
    from ..binding.skinning import bind

    if rig_function is None:
        import functools

        from ..pipeline import rig

        # A one-joint rig is measured like any other (it scores what it is worth), not left
        # out of the statistics as a failure.
        rig_function = functools.partial(rig, allow_single_joint=True)
    directory = os.fspath(directory)
    output_dir = os.fspath(output_dir)
    os.makedirs(output_dir, exist_ok=True)
    names = list(names) if names is not None else list_references(directory)
    report_progress = progress or (lambda stage, done, total: None)
    rows: dict = {}
    effective = None
    for name in names:
        report_progress(name, 0, 1)
        try:
            reference = read_reference(directory, name)
            model = load(reference.model_path)
            clock = time.perf_counter()
            result = rig_function(model, **rig_options)
            seconds = time.perf_counter() - clock
            options = getattr(result, "options", None)
            if effective is None and options is not None:
                effective = options_to_dict(options)
            field = getattr(result, "field", None)
            grid = None
            if getattr(field, "model", None) is model:
                # The grid rig() binds on: refined thin parts carry their paths (paper §5).
                from ..voxels.refine import binding_grid

                grid = binding_grid(field.grid, getattr(field, "refined", ()))
            kwargs = {}
            if options is not None:
                kwargs = {"method": options.binding, "joints_per_vertex": options.joints_per_vertex}
                if grid is None:
                    kwargs["voxel_size"] = options.voxel_size
            ours_on_artist = bind(model, reference.skeleton, grid=grid, **kwargs)
            mesh = (np.asarray(model.input_vertices), np.asarray(model.input_faces))
            row = evaluate_rig(result, reference, mesh, skin=ours_on_artist, n_poses=n_poses,
                               max_angle=max_angle, seed=seed, tolerance_factor=tolerance_factor)
            if baseline_binding:
                paper = bind(model, reference.skeleton, method=baseline_binding,
                             joints_per_vertex=kwargs.get("joints_per_vertex", 4))
                row["skin_l1_paper"] = skin_l1(paper.dense(reference.n_joints), reference.weights)
            row["seconds"] = seconds
            if pictures:
                from ..render import render_rig

                picture = f"{name}.png"
                render_rig(os.path.join(output_dir, picture), *mesh,
                           skeletons=[(reference.skeleton, "tab:blue", "artist"),
                                      (result.skeleton, "tab:red", "forcerig")],
                           views=("front", "side"), title=name)
                row["picture"] = picture
        except (ForcerigError, ValueError, MemoryError) as exc:
            row = {"error": f"{type(exc).__name__}: {exc}"}
        rows[name] = row
        report_progress(name, 1, 1)

    statistics = _statistics(rows)
    report = {
        "dataset": _as_given(directory),
        "options": {k: v for k, v in sorted(rig_options.items())},
        "rig_options": effective,
        "tolerance_factor": tolerance_factor,
        "n_poses": n_poses,
        "max_angle": max_angle,
        "seed": seed,
        "models": rows,
        "statistics": statistics,
        "targets": _targets(statistics, rows),
    }
    from ..io.atomic import atomic_write_text

    atomic_write_text(os.path.join(output_dir, "report.json"),
                      json.dumps(report, indent=1, default=_json_default) + "\n")
    atomic_write_text(os.path.join(output_dir, "report.md"), format_report(report))
    return report
