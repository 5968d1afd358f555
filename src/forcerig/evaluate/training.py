"""Learning the joint placement from folders of artists' rigs (``forcerig train``): each model
rigged up to its cleaned chains by the pipeline, labelled by its artist's joints and fitted
(:mod:`forcerig.skeleton.placement` holds the features, the labels and the fit)."""

from __future__ import annotations

import dataclasses
import os
import warnings

import numpy as np

from ..core.errors import InputError
from ..core.options import make_options
from ..io.model import load
from ..io.reference import list_references, read_reference
from ..pipeline import clean_chains, field_with
from ..skeleton.placement import Placement, fit_placement, training_rows
from ..voxels.voxelize import ThinPartWarning

__all__ = ["train_placement"]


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
