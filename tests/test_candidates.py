"""Joint candidates: 26-neighbour local minima of the force magnitude (paper §3.3)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import trimesh

import forcerig
from forcerig.skeleton.candidates import force_minima, joint_candidates
from forcerig.core.errors import InputError


def brute_force_minima(interior, magnitude):
    """Reference: strict minima, plus the first voxel of each minimal plateau, by plain Python."""
    shape = interior.shape
    points = [tuple(p) for p in np.argwhere(interior)]
    offsets = [o for o in itertools.product((-1, 0, 1), repeat=3) if any(o)]

    def neighbours(p):
        for o in offsets:
            q = (p[0] + o[0], p[1] + o[1], p[2] + o[2])
            if all(0 <= q[i] < shape[i] for i in range(3)) and interior[q]:
                yield q

    seen = set()
    found = []
    for p in points:  # np.argwhere is C order
        if p in seen:
            continue
        f = magnitude[p]
        plateau, stack = {p}, [p]
        while stack:
            q = stack.pop()
            for r in neighbours(q):
                if r not in plateau and magnitude[r] == f:
                    plateau.add(r)
                    stack.append(r)
        seen |= plateau
        if all(magnitude[r] > f for q in plateau for r in neighbours(q) if r not in plateau):
            found.append(min(plateau))
    return np.array(sorted(found), dtype=np.int64).reshape(-1, 3)


def test_single_bowl_has_its_bottom_as_the_only_candidate():
    index = np.indices((9, 9, 9)).transpose(1, 2, 3, 0)
    magnitude = ((index - [4, 3, 5]) ** 2).sum(axis=3).astype(float)
    interior = np.ones((9, 9, 9), bool)
    assert force_minima(interior, magnitude).tolist() == [[4, 3, 5]]


def test_only_interior_neighbours_count():
    # The lowest value of the array lies outside; the interior's own minimum is still found.
    magnitude = np.full((5, 5, 5), 10.0)
    magnitude[2, 2, 2] = 5.0
    magnitude[2, 2, 3] = -100.0
    interior = np.ones((5, 5, 5), bool)
    interior[2, 2, 3] = False
    assert force_minima(interior, magnitude).tolist() == [[2, 2, 2]]


def test_plateau_gives_exactly_one_candidate_its_first_voxel():
    magnitude = np.full((6, 6, 6), 3.0)
    magnitude[2:4, 2:4, 1:4] = 1.0          # a 2x2x3 plateau of equal minima
    interior = np.ones((6, 6, 6), bool)
    assert force_minima(interior, magnitude).tolist() == [[2, 2, 1]]


def test_plateau_touching_a_lower_point_is_no_minimum():
    magnitude = np.full((6, 6, 6), 3.0)
    magnitude[1:3, 1:3, 1:3] = 1.0
    magnitude[3, 3, 3] = 0.5                # lower, and 26-adjacent to the plateau's corner
    interior = np.ones((6, 6, 6), bool)
    assert force_minima(interior, magnitude).tolist() == [[3, 3, 3]]


def test_constant_field_is_one_plateau_and_one_candidate():
    interior = np.zeros((5, 6, 7), bool)
    interior[1:4, 1:5, 2:6] = True
    magnitude = np.full(interior.shape, 2.0)
    assert force_minima(interior, magnitude).tolist() == [[1, 1, 2]]


def test_separate_parts_each_have_their_own_minimum():
    interior = np.zeros((9, 3, 3), bool)
    interior[0:3] = True
    interior[6:9] = True
    magnitude = np.full(interior.shape, 5.0)
    magnitude[1, 1, 1] = 1.0
    magnitude[7, 1, 1] = 2.0
    assert force_minima(interior, magnitude).tolist() == [[1, 1, 1], [7, 1, 1]]


def test_random_fields_with_ties_match_brute_force():
    rng = np.random.default_rng(7)
    for _ in range(20):
        shape = tuple(rng.integers(3, 8, size=3))
        interior = rng.random(shape) < 0.7
        magnitude = rng.integers(0, 4, size=shape).astype(float)  # many ties and plateaus
        expected = brute_force_minima(interior, magnitude)
        assert force_minima(interior, magnitude).tolist() == expected.tolist()


def test_bad_input_is_refused():
    with pytest.raises(InputError):
        force_minima(np.ones((3, 3, 3), bool), np.ones((3, 3, 4)))
    magnitude = np.ones((3, 3, 3))
    magnitude[1, 1, 1] = np.nan
    with pytest.raises(InputError):
        force_minima(np.ones((3, 3, 3), bool), magnitude)


def test_joint_candidates_of_a_field_are_minima_of_its_points():
    field = forcerig.force_field(trimesh.creation.capsule(height=1.0, radius=0.3), voxel_size=1 / 24)
    rows = joint_candidates(field)
    assert len(rows) >= 1
    grid = field.grid
    magnitude = field.to_grid(field.magnitude, fill=np.inf)
    for row in rows:
        x, y, z = grid.voxels[row]
        box = magnitude[max(x - 1, 0):x + 2, max(y - 1, 0):y + 2, max(z - 1, 0):z + 2]
        assert field.magnitude[row] == box.min()
