"""The pipeline stage by stage: ``rig()`` calls the stages of its docstring by name and in order,
the conveniences built from the same calls give the same results, the stage numbers agree, and
the result types import no stage."""

from __future__ import annotations

import ast
import inspect
import pathlib
import re
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest

import forcerig
from forcerig import pipeline
from forcerig.voxels.refine import binding_grid

DATA = pathlib.Path(__file__).parent / "data"
ROOT = pathlib.Path(__file__).parent.parent

#: Modules that hold numerical stages (or the numba kernels they run).
STAGE_MODULES = ("forcerig.io.model", "forcerig.voxels.voxelize", "forcerig.field.force", "forcerig.field.buried",
                 "forcerig.voxels.refine", "forcerig.skeleton.candidates", "forcerig.skeleton.thinning",
                 "forcerig.binding.skinning", "forcerig.pipeline", "forcerig.field.rays.octree",
                 "forcerig.field.rays.embree", "forcerig.skeleton.steps", "forcerig.skeleton.graph",
                 "forcerig.skeleton.placement", "forcerig.geometry.topology", "numba", "scipy", "trimesh")


def _docstring_stages(function) -> list[tuple[int, str]]:
    """``(number, function name)`` of each numbered item of ``function``'s docstring: the
    first function the item names that the body calls (None if it names none)."""
    doc = inspect.getdoc(function)
    items = re.findall(r"^(\d+)\. (.*?)(?=^\d+\. |^\S|\Z)", doc, flags=re.M | re.S)
    called = set(_calls_in_order(function))
    named = [(int(n), re.findall(r":func:`~?(?:[\w.]+\.)?(\w+)`", text)) for n, text in items]
    return [(n, next((name for name in names if name in called), None)) for n, names in named]


#: The pipeline's functions that run a stretch of the stage sequence, which is written once
#: across them: a call to one stands for the calls it makes.
STAGE_RUNNERS = ("field_with", "clean_chains", "skeletonize", "know_body", "bind_with")


def _calls_in_order(function) -> list[str]:
    """Names of the functions ``function``'s body calls, in the order the calls appear, with a
    call to one of the pipeline's :data:`STAGE_RUNNERS` replaced by the calls it makes."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
    calls = [node for node in ast.walk(tree) if isinstance(node, ast.Call)
             and isinstance(node.func, ast.Name)]
    names = []
    for call in sorted(calls, key=lambda c: (c.lineno, c.col_offset)):
        name = call.func.id
        if name in STAGE_RUNNERS and name != function.__name__:
            names += _calls_in_order(getattr(pipeline, name))
        else:
            names.append(name)
    return names


def test_rig_calls_every_stage_of_its_docstring_by_name_in_order():
    stages = _docstring_stages(pipeline.rig)
    assert [n for n, _ in stages] == list(range(1, 18))
    names = [name for _, name in stages]
    assert None not in names
    called = [name for name in _calls_in_order(pipeline.rig) if name in names]
    assert called == names
    # Each is a public function of the module the docstring names.
    for name in names:
        assert not name.startswith("_") and callable(getattr(pipeline, name))


def test_the_conveniences_call_the_same_stages_in_the_same_order():
    from forcerig.pipeline import field_with, force_field, know_body, skeletonize

    rig_stages = [name for _, name in _docstring_stages(pipeline.rig)]
    field_stages = [name for _, name in _docstring_stages(field_with)]
    skeleton_stages = [name for _, name in _docstring_stages(skeletonize)]
    body_stages = [name for _, name in _docstring_stages(know_body)]
    assert [n for n, _ in _docstring_stages(field_with)] == list(range(1, 7))
    assert [n for n, _ in _docstring_stages(skeletonize)] == list(range(7, 14))
    assert [n for n, _ in _docstring_stages(know_body)] == list(range(14, 17))
    assert field_stages + skeleton_stages + body_stages == rig_stages[:16]
    for function, names in ((field_with, field_stages), (skeletonize, skeleton_stages),
                            (know_body, body_stages)):
        assert [c for c in _calls_in_order(function) if c in names] == names
    # The stage sequence is written once: force_field runs field_with's, rig its four stretches.
    assert [c for c in _calls_in_order(force_field) if c in field_stages] == field_stages
    tree = ast.parse(textwrap.dedent(inspect.getsource(pipeline.rig)))
    direct = [n.func.id for n in sorted(ast.walk(tree), key=lambda n: getattr(n, "lineno", 0))
              if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
              and n.func.id in STAGE_RUNNERS]
    assert direct == ["field_with", "skeletonize", "know_body", "bind_with"]


def test_the_readme_numbers_the_stages_as_rig_does():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    table = readme.split("## How each stage maps to the paper")[1].split("\n## ")[0]
    numbered = re.findall(r"^\| (\d+)(?:-(\d+))?\. ", table, flags=re.M)
    covered = [n for first, last in numbered
               for n in range(int(first), int(last or first) + 1)]
    assert covered == list(range(1, len(_docstring_stages(pipeline.rig)) + 1))


@pytest.mark.parametrize("module, number", [("io.model", 1), ("voxels.voxelize", 2),
                                            ("field.directions", 3),
                                            ("skeleton.candidates", 7),
                                            ("skeleton.thinning", 8),
                                            ("binding.skinning", 17)])
def test_each_stage_module_says_its_number(module, number):
    import importlib

    assert importlib.import_module(f"forcerig.{module}").__doc__.startswith(f"Stage {number}:")


def test_rig_is_force_field_then_skeletonize_then_bind_bit_for_bit():
    seen = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # thin parts, bones outside: both runs warn alike
        # The generic plan: the body stage keeps the curve skeleton as it is.
        result = forcerig.rig(DATA / "ant.ply", voxel_size=1 / 32, body="generic",
                              progress=lambda *report: seen.append(report))
        field = forcerig.force_field(DATA / "ant.ply", voxel_size=1 / 32)
        skeleton = forcerig.skeletonize(field)
    binding = forcerig.bind(field.model, skeleton, grid=binding_grid(field.grid, field.refined))
    for a, b in ((result.field.magnitude, field.magnitude), (result.field.vectors, field.vectors),
                 (result.skeleton.positions, skeleton.positions),
                 (result.skeleton.parents, skeleton.parents),
                 (result.binding.joints, binding.joints),
                 (result.binding.weights, binding.weights)):
        np.testing.assert_array_equal(a, b)
    assert len(result.field.refined) == len(field.refined)
    stages = list(dict.fromkeys(stage for stage, _, _ in seen))
    assert stages == ["load", "voxelize", "scene", "rays", "skeleton", "body", "bind"]
    # Every stage is reported as starting and, at its last report, as done.
    for stage in stages:
        reports = [(done, total) for s, done, total in seen if s == stage]
        assert reports[0][0] == 0 and reports[-1][0] == reports[-1][1]
    assert list(result.timings) == ["load", "voxelize", "scene", "rays", "refine", "skeleton",
                                    "body", "bind"]
    assert list(result.field.timings) == ["load", "voxelize", "scene", "rays", "refine"]
    assert list(field.timings) == list(result.field.timings)


def test_without_refinement_nothing_is_timed_as_refine():
    result = forcerig.rig(DATA / "nut.ply", voxel_size=1 / 24, max_refinement=1,
                          allow_single_joint=True)
    assert "refine" not in result.timings and result.field.refined == ()


@pytest.mark.parametrize("statement", [
    "import forcerig.core.results",
    "import forcerig.core.options",
    "from forcerig.core.results import Model, Grid, ForceField, Skeleton, Binding, Rig",
    "from forcerig.core.options import RigOptions, SkeletonOptions",
    "import numpy as np; from forcerig.core.results import Rig, Binding, Skeleton;"
    " Rig(None, Skeleton(np.zeros((1, 3)), np.array([-1]), ('root',), np.zeros(1),"
    " np.zeros(1), np.zeros((0, 2), dtype=np.int64)), Binding(np.zeros((1, 1), dtype=np.int64),"
    " np.ones((1, 1)), 'rigid'))",
])
def test_the_result_types_import_no_stage(statement):
    probe = (f"{statement}\nimport sys\n"
             f"print(sorted(m for m in {STAGE_MODULES!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True, cwd=ROOT, env={**__import__("os").environ,
                                                    "PYTHONPATH": str(ROOT / "src")})
    assert out.stdout.strip() == "[]"


def test_the_stage_modules_use_the_result_types():
    from forcerig.field import force
    from forcerig.io import model
    from forcerig.core import results
    from forcerig.binding import skinning
    from forcerig.voxels import voxelize
    from forcerig import skeleton

    assert (model.Model, voxelize.Grid, force.ForceField, skeleton.Skeleton, skinning.Binding,
            pipeline.Rig) == (results.Model, results.Grid, results.ForceField, results.Skeleton,
                              results.Binding, results.Rig)
