"""Learning from folders of artists' rigs (``forcerig train``): the joint placement, each model
rigged up to its cleaned chains by the pipeline, labelled by its artist's joints and fitted
(:mod:`forcerig.skeleton.placement` holds the features, the labels and the fit); and the body
stage's tables (``forcerig train --body-tables``; :mod:`forcerig.body.placing` and
:mod:`forcerig.body.tables` hold the rows and the fit)."""

from __future__ import annotations

import dataclasses
import os
import warnings

import numpy as np

from ..body.names import read_plan
from ..body.placing import PLACED_PLANS, body_interior, rig_body
from ..body.placing import training_rows as body_training_rows
from ..body.tables import fit_tables, load_tables
from ..core.errors import InputError
from ..core.options import make_options
from ..io.model import load
from ..io.reference import list_references, read_reference
from ..pipeline import clean_chains, field_with
from ..skeleton.placement import Placement, fit_placement, training_rows
from ..voxels.voxelize import ThinPartWarning

__all__ = ["train_placement", "train_tables"]


def train_placement(directories, *, progress=None, seed: int = 0, options=None) -> Placement:
    """Train a placement on folders of artist rigs laid out like the shared data
    (``NAME.bind.obj`` and ``NAME.joints.json``; :mod:`forcerig.io.reference`).

    Every model is rigged up to its cleaned chains with ``options`` (default
    :class:`forcerig.pipeline.RigOptions`), and its artist's deforming joints label them
    (:func:`training_rows`).

    Parameters
    ----------
    directories : str or sequence of str
    progress : callable, optional
        ``progress(name, done, total)``.
    seed : int
    options : RigOptions, optional

    Returns
    -------
    Placement

    Raises
    ------
    InputError
        A folder holds no rigged model, or too few to learn from.
    MissingDependencyError
        scikit-learn is missing.
    """
    if isinstance(directories, (str, os.PathLike)):
        directories = [directories]
    options = make_options(options)
    jobs = []
    for directory in directories:
        names = list_references(directory)
        if not names:
            raise InputError("no rigged model (NAME.bind.obj with NAME.joints.json) here",
                             os.fspath(directory))
        jobs += [(os.fspath(directory), n) for n in names]
    report = progress or (lambda name, done, total: None)
    cx, cy, px, py = [], [], [], []
    for done, (directory, name) in enumerate(jobs):
        report(name, done, len(jobs))
        reference = read_reference(directory, name, allow_unweighted=True)
        model = load(reference.model_path)
        with warnings.catch_warnings():
            # Parts too thin for a voxel only lack curves; they teach nothing either way.
            warnings.simplefilter("ignore", ThinPartWarning)
            # The base grid's chains only: the refinement's local grids are not needed.
            field = field_with(model, dataclasses.replace(options, max_refinement=1))
        stage = clean_chains(field, options.skeleton)
        a, b, c, d = training_rows(field, stage, reference.skeleton.positions,
                                   reference.skeleton.surface_distance)
        cx.append(a), cy.append(b), px.append(c), py.append(d)
    report("", len(jobs), len(jobs))
    meta = {"models": [n for _, n in jobs],
            "folders": sorted({os.path.basename(os.path.normpath(d)) for d, _ in jobs})}
    return fit_placement(np.vstack(cx), np.concatenate(cy), np.vstack(px), np.concatenate(py),
                         meta=meta, seed=seed)


def train_tables(folders, *, options=None, plan=None, progress=None) -> dict:
    """The body tables learned from the artist rigs in ``folders`` (``forcerig train --body-tables``).

    Each rig (``NAME.glb`` or the extracted ``NAME.bind.obj`` / ``.joints.json`` /
    ``.skin.npz``, :func:`forcerig.io.reference.list_references`) is voxelised with the
    field options of ``options`` (the force field's grid and refined thin parts, as a rig
    would have), its deforming joints' names read into roles and its plan read from them
    (:func:`forcerig.body.names.read_plan`) and its rows read
    (:func:`forcerig.body.placing.training_rows`) unless ``plan`` is given; rigs of ``generic`` are
    skipped.

    Parameters
    ----------
    folders : sequence of str
    options : RigOptions, optional
        Field options (voxel size, refinement ...); default the library's.
    plan : str, optional
        Every rig's plan.
    progress : callable, optional
        ``progress(name, done, total)`` after each rig.

    Returns
    -------
    dict
        :func:`forcerig.body.tables.fit_tables`'s tables, ``meta`` naming the rigs used.

    Raises
    ------
    InputError
        A folder holds no rig, or no rig has a placed plan.
    """
    options = make_options(options)
    listed = []
    for folder in folders:
        names = list_references(folder)
        if not names:
            raise InputError("no artist rigs in this folder", folder)
        listed += [(folder, name) for name in names]
    by_plan: dict = {}
    used = []
    for done, (folder, name) in enumerate(listed, 1):
        reference = read_reference(folder, name, allow_unweighted=True)
        skeleton = reference.skeleton
        rig_plan = plan or read_plan(reference.names, skeleton.parents, skeleton.positions)
        if rig_plan in PLACED_PLANS:
            roles, body = rig_body(reference, rig_plan)
            model = load(reference.model_path)
            field = field_with(model, options)
            interior = body_interior(field.model, field, body)
            by_plan.setdefault(rig_plan, []).append(
                body_training_rows(interior, rig_plan, roles, skeleton.positions))
            used.append(f"{os.path.basename(os.path.normpath(folder))}/{name} ({rig_plan})")
        if progress is not None:
            progress(name, done, len(listed))
    if not by_plan:
        raise InputError("no rig with a body plan (humanoid, quadruped, winged, multilegged, "
                         "limbless) among the rigs", folders[0])
    # The joint modes are chosen by scoring whole rigs under cross-validation by source pack
    # (benchmarks/train_body.py); a studio's tables keep the shipped ones.
    return fit_tables(by_plan, meta={"rigs": len(used), "models": used},
                      joints=load_tables().get("joints"))
