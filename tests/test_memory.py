"""The voxel-size and memory checks: no overflow at any voxel size, a budget that can be raised,
and refusals that say which voxel size fits and how to raise the budget. (Whether the estimate
bounds real peaks is measured by benchmarks/bench_memory.py, not here.)"""

from __future__ import annotations

import re

import numpy as np
import pytest

import forcerig
from bad_inputs import CUBE_FACES, CUBE_VERTICES
from forcerig.cli import main
from forcerig.core.errors import OptionError
from forcerig.core.defaults import DEFAULT_MEMORY_LIMIT
from forcerig.core.options import parse_memory_limit
from forcerig.voxels import memory
from forcerig.voxels.memory import (ASSUMED_JOINTS, MAX_GRID_CELLS, _grid_counts, _needed,
                                  check_memory, check_voxel_size, estimate_memory, format_bytes)
from forcerig.voxels.voxelize import voxelize


@pytest.fixture(scope="module")
def cube():
    return forcerig.load((CUBE_VERTICES, CUBE_FACES), source="cube.obj")


def _suggested(message: str) -> float:
    return float(re.search(r"use voxel_size >= ([0-9.e+-]+)", message).group(1).rstrip(","))


@pytest.mark.parametrize("voxel_size", [2.32e-7, 1e-300, 5e-324, 1e-8])
def test_tiny_voxel_sizes_are_refused_not_overflowed(cube, voxel_size):
    with pytest.raises(OptionError) as info:
        voxelize(cube, voxel_size)
    message = str(info.value)
    assert message.startswith("cube.obj: voxel_size ")
    suggested = _suggested(message)
    check_voxel_size(cube, suggested)  # the size offered fits
    with pytest.raises(OptionError):
        forcerig.rig((CUBE_VERTICES, CUBE_FACES), voxel_size=voxel_size)


def test_sizes_whose_int64_cell_count_wraps_negative_are_refused(cube):
    sizes = np.geomspace(1e-8, 1e-5, 3000)
    wrapping = []
    for h in sizes:
        cells = 1
        for n in _grid_counts(cube, float(h))[1]:
            cells *= int(n)
        if ((cells + 2**63) % 2**64) - 2**63 < 0:  # what np.prod(..., dtype=int64) gives
            wrapping.append(float(h))
    assert len(wrapping) > 100
    for h in wrapping[::50]:
        with pytest.raises(OptionError, match="cells a grid may hold"):
            check_voxel_size(cube, h)


@pytest.mark.parametrize("text, expected", [
    ("4GiB", 4 * 2**30), ("4 GiB", 4 * 2**30), ("500MB", 500_000_000), ("8G", 8 * 2**30),
    ("1.5GiB", 3 * 2**29), ("512MiB", 2**29), ("1048576", 2**20), (2**31, 2**31),
    (3.0e9, 3_000_000_000), ("2TiB", 2 * 2**40), ("64k", 65536)])
def test_memory_limit_sizes(text, expected):
    assert parse_memory_limit(text) == expected


@pytest.mark.parametrize("bad", ["lots", "", "-1GiB", "4 GB B", 0, -5, float("nan"), True, None,
                                 "0.1"])
def test_bad_memory_limits_are_option_errors(bad):
    with pytest.raises(OptionError, match="memory_limit must be"):
        parse_memory_limit(bad)
    with pytest.raises(OptionError, match="memory_limit must be"):
        forcerig.make_options(memory_limit=bad)


def test_the_default_budget_is_2_gib():
    assert DEFAULT_MEMORY_LIMIT == 2 * 2**30
    assert forcerig.RigOptions().memory_limit == 2 * 2**30
    assert forcerig.make_options(memory_limit="3GiB").memory_limit == 3 * 2**30
    # Parsed once, where the options are made: the stages are handed bytes.
    assert forcerig.RigOptions(memory_limit="3GiB").memory_limit == 3 * 2**30
    assert forcerig.RigOptions(memory_limit=5e8).memory_limit == 500_000_000


def test_the_stages_take_bytes_only(cube):
    with pytest.raises(OptionError, match="memory_limit must be a positive number of bytes"):
        check_memory(cube, 0.05, "4GiB")


def test_the_size_offered_is_the_smallest_that_fits(cube):
    limit = 700 * 2**20
    with pytest.raises(OptionError) as info:
        check_voxel_size(cube, 0.002, limit)
    message = str(info.value)
    assert "more than the memory limit of 700 MiB" in message
    assert "raise the limit with memory_limit," in message
    suggested = _suggested(message)
    check_voxel_size(cube, suggested, limit)
    with pytest.raises(OptionError):
        check_voxel_size(cube, suggested * 0.995, limit)
    # Raising the budget to what the message says lets the size through.
    raise_to = int(re.search(r"e\.g\. to (\d+)GiB", message).group(1))
    check_voxel_size(cube, 0.002, parse_memory_limit(f"{raise_to}GiB"))


def test_the_issue_s_cube_at_0_0025_is_refused_before_any_work(cube):
    """It ran 212 s and peaked at 10.2 GB under the old cell-count check."""
    with pytest.raises(OptionError) as info:
        voxelize(cube, 0.0025)
    assert _suggested(str(info.value)) > 0.0025


def test_a_budget_below_the_interpreter_s_own_needs_says_so(cube):
    with pytest.raises(OptionError) as info:
        forcerig.rig((CUBE_VERTICES, CUBE_FACES), memory_limit="1MiB")
    message = str(info.value)
    # What the largest voxel size needs: the interpreter and its libraries in this process
    # (the JIT's numba or the ahead-of-time kernels, trimesh), a few MiB for the cube.
    least = _needed(cube, 0.5, None, ASSUMED_JOINTS)[2]
    assert memory._BASE_BYTES < least < 2**30
    assert f"no voxel size fits in 1 MiB for this mesh (it needs about {format_bytes(least)} " \
           "at any voxel size); raise the limit with memory_limit, e.g. to 1GiB" in message


def test_the_later_stages_are_checked_with_the_real_interior_and_joints(cube):
    h = 1 / 64
    n = int(np.prod(_grid_counts(cube, h)[1]))
    cells = n
    field_peak = estimate_memory(cells, n, 1, 12, 8)
    check_memory(cube, h, int(field_peak) + 1, interior=n, joints=1)
    with pytest.raises(OptionError, match=r"interior voxels\), which needs about"):
        check_memory(cube, h, int(field_peak) - 1, interior=n, joints=1)
    # More joints, larger binding tables (on a mesh whose binding is the peak).
    assert estimate_memory(cells, n, 200, 100_000, 2_000_000) \
        > estimate_memory(cells, n, ASSUMED_JOINTS, 100_000, 2_000_000) \
        > estimate_memory(cells, n, 2, 100_000, 2_000_000)


def test_estimates_grow_with_the_grid_and_stay_finite_as_floats():
    assert estimate_memory(1e6, 5e5) < estimate_memory(2e6, 5e5) < estimate_memory(2e6, 1e6)
    assert estimate_memory(float("inf")) == float("inf")
    assert MAX_GRID_CELLS == 2**31 - 1


def _ball_file(tmp_path):
    import trimesh

    path = tmp_path / "ball.obj"
    trimesh.creation.icosphere(2).export(path)
    return str(path)


def test_cli_memory_limit_is_passed_through(tmp_path, capsys):
    path = _ball_file(tmp_path)
    status = main(["field", path, "-q", "--voxel-size", "0.004", "--memory-limit", "500MB"])
    err = capsys.readouterr().err
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("forcerig: error: ")
    assert "ball.obj" in lines[0] and "memory limit of 477 MiB" in lines[0]
    assert "use --voxel-size >= " in lines[0] and "raise the limit with --memory-limit, e.g." in lines[0]
    status = main(["rig", path, "-q", "--memory-limit", "plenty", "-o", str(tmp_path / "r.glb")])
    assert status == 2 and "--memory-limit must be" in capsys.readouterr().err
    assert not (tmp_path / "r.glb").exists()


def test_cli_help_documents_the_memory_limit(capsys):
    with pytest.raises(SystemExit):
        main(["rig", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "--memory-limit SIZE" in out and "(default: 2GiB)" in out


def test_rig_checks_the_binding_with_the_skeleton_s_joints(monkeypatch):
    import trimesh

    import forcerig.pipeline as pipeline

    calls = []
    real = pipeline.check_memory

    def spy(model, voxel_size, memory_limit, interior=None, joints=ASSUMED_JOINTS,
            refined_interior=0):
        calls.append((voxel_size, memory_limit, interior, joints, refined_interior))
        return real(model, voxel_size, memory_limit, interior=interior, joints=joints,
                    refined_interior=refined_interior)

    monkeypatch.setattr(pipeline, "check_memory", spy)
    capsule = trimesh.creation.capsule(height=2.0, radius=0.4, count=[16, 16])
    result = forcerig.rig(capsule, memory_limit="3GiB")
    refined = sum(piece.field.grid.n_interior for piece in result.field.refined)
    assert calls == [(result.field.grid.voxel_size, 3 * 2**30, result.field.grid.n_interior,
                      result.skeleton.n_joints, refined)]


def test_the_mesh_terms_let_a_two_million_triangle_mesh_fit_the_default_budget():
    """A valid 2M-triangle OBJ peaks under 1 GiB at the default voxel size with tens of
    joints (issue 22): the estimate made before any work, with 32 joints assumed and the grid
    of the default voxel size, stays inside the default 2 GiB (it said 2.2 GiB)."""
    cells = 66.0 ** 3
    before = estimate_memory(cells, 0.3 * cells, ASSUMED_JOINTS, faces=2_000_000,
                             vertices=1_000_000)
    assert before < DEFAULT_MEMORY_LIMIT
    # Above the diffusion's size the weighting's (vertices x joints) table still counts, once
    # it outgrows the skeleton's winding-number tree over the faces.
    assert estimate_memory(cells, 0.3 * cells, 80, 2_000_000, 1_000_000) > before


def test_refined_thin_parts_count_in_the_estimate():
    assert estimate_memory(1e5, 1e4, 20, 1000, 500, refined_interior=4e4) \
        - estimate_memory(1e5, 1e4, 20, 1000, 500) == pytest.approx(2500.0 * 4e4, rel=0.5)


def test_the_estimate_s_mirrors_of_other_modules_limits_agree_with_them():
    """memory.py sits below the field and beside the refinement: it repeats their limits."""
    from forcerig.core.defaults import DEFAULT_N_RAYS
    from forcerig.field import buried, force
    from forcerig.voxels import refine

    assert memory._RAY_PAIRS_MAX == force.PAIRS_PER_BLOCK
    assert memory._BURIED_RAYS_MAX == buried.BURIED_RAYS_PER_PASS
    assert (memory._REFINED_SHARE, memory._REGION_CELLS) == (refine.MAX_REFINED_SHARE,
                                                             refine.MAX_REGION_CELLS)
    assert memory.DEFAULT_N_RAYS == DEFAULT_N_RAYS


def test_a_thin_model_counts_the_refinement_budget_before_it_is_refined():
    """A plate 1/100 thick (mean thickness about 1.3 voxels at 1/64) is thin; a cube is not."""
    plate = forcerig.load(([(x, y, z) for x, y, z in np.array(CUBE_VERTICES) * [1, 1, 0.01]],
                           CUBE_FACES), source="plate.obj")
    cube = forcerig.load((CUBE_VERTICES, CUBE_FACES), source="cube.obj")
    h = 1 / 64
    for model, thin in ((plate, True), (cube, False)):
        n = 1000
        unknown = _needed(model, h, n, ASSUMED_JOINTS)[2]
        refined = _needed(model, h, n, ASSUMED_JOINTS, refined_interior=0)[2]
        cells = float(np.prod(_grid_counts(model, h)[1]))
        budget = memory._REFINED_BUDGET_CELL * max(memory._REFINED_SHARE * cells,
                                                   memory._REGION_CELLS)
        assert unknown - refined == (pytest.approx(budget, rel=0.05) if thin else 0.0)
