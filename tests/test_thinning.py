"""The force-ordered thinning with the paper's two rules (§3.3) and the border, hole and end rules."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy import ndimage

import forcerig
from forcerig.skeleton.candidates import force_minima
from forcerig.core.errors import InputError
from forcerig.skeleton import euler_loops
from forcerig.skeleton.thinning import KEEP_EVERY_END, neighbour_counts, thin

VOXEL = 1 / 40


def field_of(mesh, voxel_size=VOXEL):
    field = forcerig.force_field(mesh, voxel_size=voxel_size)
    magnitude = field.to_grid(field.magnitude, fill=np.inf)
    keep = np.zeros(field.grid.shape, bool)
    keep[tuple(force_minima(field.grid.interior, magnitude).T)] = True
    return field, magnitude, keep


def n_parts(points):
    return ndimage.label(points, structure=np.ones((3, 3, 3)))[1]


@pytest.fixture(scope="module")
def capsule():
    # Axis along z from -0.6 to 0.6, caps out to +-0.75.
    return field_of(trimesh.creation.capsule(height=1.2, radius=0.15))


def test_capsule_thins_to_a_curve_along_its_axis_with_ends(capsule):
    field, magnitude, keep = capsule
    thinned = thin(field.grid.interior, magnitude, keep, end_isolation=KEEP_EVERY_END)
    counts = neighbour_counts(thinned)[thinned]
    assert n_parts(thinned) == 1
    assert (counts == 1).sum() == 2 and (counts <= 2).all()    # a simple curve
    centres = field.grid.centers_of(np.argwhere(thinned))
    axis = field.model.to_input(centres)
    h = VOXEL / field.model.scale
    assert np.abs(axis[:, :2]).max() <= 1.0 * h                 # on the axis
    # Its ends come within about a radius (0.15) of the caps' centres (+-0.6): peeling reaches
    # the axis near a cap only once the cap has been peeled back as far as the sides.
    assert axis[:, 2].max() > 0.6 - 1.5 * 0.15 and axis[:, 2].min() < -0.6 + 1.5 * 0.15


def test_without_keeping_ends_a_capsule_shrinks_to_its_candidates(capsule):
    # The literal rules: an end has one neighbour part, so rule 2 lets it go, down to rule 1:
    # what is left is the curve between the candidates, none of the limb beyond them.
    field, magnitude, keep = capsule
    thinned = thin(field.grid.interior, magnitude, keep, keep_holes=False, keep_ends=False,
                   end_isolation=KEEP_EVERY_END)
    assert thinned[keep].all()
    z = np.argwhere(thinned)[:, 2]
    kept_z = np.argwhere(keep)[:, 2]
    assert z.min() == kept_z.min() and z.max() == kept_z.max()
    counts = neighbour_counts(thinned)[thinned]
    assert (counts == 1).sum() == min(2, int(keep.sum()))
    # With no candidate at all, a capsule (contractible) shrinks to a single point.
    alone = thin(field.grid.interior, magnitude, np.zeros_like(keep), keep_ends=False,
                 end_isolation=KEEP_EVERY_END)
    assert alone.sum() == 1


def test_torus_keeps_one_loop_and_solids_none():
    torus, magnitude, keep = field_of(trimesh.creation.torus(major_radius=1.0, minor_radius=0.3))
    thinned = thin(torus.grid.interior, magnitude, keep, end_isolation=KEEP_EVERY_END)
    assert euler_loops(torus.grid.interior) == 1
    assert euler_loops(thinned) == 1 and n_parts(thinned) == 1
    # An O, not a C: every point of the ring has two neighbours.
    assert (neighbour_counts(thinned)[thinned] == 2).all()
    for mesh in (trimesh.creation.box((1.0, 0.7, 0.5)), trimesh.creation.icosphere(3)):
        solid, magnitude, keep = field_of(mesh)
        thinned = thin(solid.grid.interior, magnitude, keep, end_isolation=KEEP_EVERY_END)
        assert euler_loops(thinned) == 0 and n_parts(thinned) == 1


def test_removing_inner_points_would_punch_holes():
    # Why only border points go in a pass: rule 2 alone also deletes deep points of a block,
    # which opens cavities (its empty space splits into more parts).
    block = np.zeros((12, 12, 12), bool)
    block[1:11, 1:11, 1:11] = True
    index = np.indices(block.shape).transpose(1, 2, 3, 0)
    magnitude = -((index - 5.5) ** 2).sum(axis=3).astype(float)   # higher force inside first
    keep = np.zeros_like(block)
    literal_anywhere = thin(block, magnitude, keep, border_only=False, keep_holes=False,
                            keep_ends=False, end_isolation=KEEP_EVERY_END)
    assert ndimage.label(~literal_anywhere)[1] > 1 or euler_loops(literal_anywhere) > 0
    border = thin(block, magnitude, keep, border_only=True, keep_holes=False, keep_ends=False,
                  end_isolation=KEEP_EVERY_END)
    assert ndimage.label(~border)[1] == 1 and euler_loops(border) == 0
    assert n_parts(border) == 1


def test_a_one_voxel_sheet_shrinks_without_holes():
    sheet = np.zeros((3, 20, 14), bool)
    sheet[1, 1:19, 1:13] = True
    rng = np.random.default_rng(3)
    magnitude = rng.random(sheet.shape)
    keep = np.zeros_like(sheet)
    kept = thin(sheet, magnitude, keep, end_isolation=KEEP_EVERY_END)
    assert euler_loops(kept) == 0 and n_parts(kept) == 1
    assert kept.sum() < 0.3 * sheet.sum()
    # With isolated ends only, fewer curves remain; with no ends kept, a single point.
    isolated = thin(sheet, magnitude, keep, end_isolation=3)
    assert euler_loops(isolated) == 0 and n_parts(isolated) == 1
    assert isolated.sum() < kept.sum()
    assert thin(sheet, magnitude, keep, keep_ends=False, end_isolation=KEEP_EVERY_END).sum() == 1
    # Rule 2 alone opens holes in the sheet: loops appear in a shape that has none.
    literal = thin(sheet, magnitude, keep, keep_holes=False, keep_ends=False,
                   end_isolation=KEEP_EVERY_END)
    assert euler_loops(literal) > 0


def test_candidates_survive_and_result_is_a_subset():
    field, magnitude, _ = field_of(trimesh.creation.box((1.0, 0.6, 0.4)))
    rng = np.random.default_rng(11)
    interior = field.grid.interior
    keep = interior & (rng.random(interior.shape) < 0.01)
    thinned = thin(interior, magnitude, keep, end_isolation=KEEP_EVERY_END)
    assert (thinned <= interior).all()
    assert thinned[keep].all()
    assert n_parts(thinned) == 1


def test_thinning_is_deterministic_and_leaves_inputs_alone():
    field, magnitude, keep = field_of(trimesh.creation.torus(1.0, 0.4))
    before = magnitude.copy(), keep.copy(), field.grid.interior.copy()
    first = thin(field.grid.interior, magnitude, keep, end_isolation=KEEP_EVERY_END)
    second = thin(field.grid.interior, magnitude, keep, end_isolation=KEEP_EVERY_END)
    assert (first == second).all()
    assert (magnitude == before[0]).all() and (keep == before[1]).all()
    assert (field.grid.interior == before[2]).all()


def test_shapes_must_agree():
    with pytest.raises(InputError):
        thin(np.ones((3, 3, 3), bool), np.ones((3, 3, 3)), np.ones((3, 3, 2), bool),
             end_isolation=KEEP_EVERY_END)


def test_shift_growth_matches_the_adjacency_tables():
    # The connectivity tests grow by bit shifts; the tables of _cube_tables are the reference.
    from forcerig.skeleton.thinning import _ADJ6, _ADJ26, _N18, _grow6, _grow26

    def grow(seed, allowed, adjacency):
        seen = frontier = seed
        while frontier:
            grown = 0
            for i in range(27):
                if (frontier >> i) & 1:
                    grown |= int(adjacency[i])
            frontier = grown & allowed & ~seen
            seen |= frontier
        return seen

    rng = np.random.default_rng(0)
    full = (1 << 27) - 1 - (1 << 13)
    for _ in range(3000):
        allowed = int(rng.integers(0, 1 << 27)) & full & int(rng.integers(0, 1 << 27))
        if not allowed:
            continue
        bits = [i for i in range(27) if (allowed >> i) & 1]
        seed = 1 << int(rng.choice(bits))
        assert _grow26(np.int64(seed), np.int64(allowed)) == grow(seed, allowed, _ADJ26)
        empty = allowed & int(_N18)
        if empty:
            seed6 = 1 << int(rng.choice([i for i in range(27) if (empty >> i) & 1]))
            assert _grow6(np.int64(seed6), np.int64(empty)) == grow(seed6, empty, _ADJ6)
