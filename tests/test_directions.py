"""Stage 3: ray directions, on a spherical Fibonacci lattice or along the voxel grid, and their
weights (paper §3.1, ref. [1])."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from forcerig.field.directions import (lattice_steps, ray_directions, solid_angle_weights,
                                       sphere_directions)
from forcerig.core.errors import OptionError
from forcerig.pipeline import RigOptions


@pytest.mark.parametrize("n", [1, 6, 50, 100, 101, 1000])
def test_unit_vectors_of_the_asked_number(n):
    d = sphere_directions(n)
    assert d.shape == (n, 3) and d.dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=0, atol=1e-15)


def test_default_count_is_the_rigs():
    # Called without a count, the directions are as many as a rig casts by default.
    assert sphere_directions().shape == (RigOptions().n_rays, 3)


def test_deterministic_bit_for_bit():
    a = sphere_directions(100)
    b = sphere_directions(100)
    assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("n", [50, 100, 500])
def test_equal_area_bands(n):
    # Archimedes: equally spaced heights cut the sphere into bands of equal area, so sorted
    # z must step by exactly 2/n from 1 - 1/n down to -1 + 1/n.
    z = np.sort(sphere_directions(n)[:, 2])[::-1]
    np.testing.assert_allclose(z, 1.0 - (2.0 * np.arange(n) + 1.0) / n, atol=1e-14)


@pytest.mark.parametrize("n", [50, 100, 500])
def test_evenly_spread(n):
    d = sphere_directions(n)
    dist, _ = cKDTree(d).query(d, k=2)
    nearest = dist[:, 1]
    # The mean spacing of n points on the unit sphere is about sqrt(4 pi / n); a Fibonacci
    # lattice keeps every nearest neighbour within 0.85-1.0 of it (measured 0.872-0.995),
    # while n uniformly random points spread from about 0.1 to 1.5 of it.
    spacing = np.sqrt(4 * np.pi / n)
    assert nearest.min() > 0.85 * spacing
    assert nearest.max() < 1.0 * spacing
    assert nearest.std() / nearest.mean() < 0.03
    rng = np.random.default_rng(0)
    random = rng.normal(size=(n, 3))
    random /= np.linalg.norm(random, axis=1, keepdims=True)
    rdist, _ = cKDTree(random).query(random, k=2)
    assert rdist[:, 1].std() / rdist[:, 1].mean() > 5 * nearest.std() / nearest.mean()


@pytest.mark.parametrize("n", [50, 100, 500])
def test_vectors_nearly_cancel(n):
    # By the z-symmetry of the heights the z components cancel exactly; the golden-angle turns
    # leave the x, y sums below 1e-3 n (measured 2.4e-4 n at n = 100). The force at a sphere's
    # centre is this sum over R^2, so it bounds the lattice's own error there.
    total = sphere_directions(n).sum(axis=0)
    assert abs(total[2]) < 1e-12
    assert np.linalg.norm(total) < 1e-3 * n


@pytest.mark.parametrize("bad", [0, -3, 2.5, "100", None])
def test_bad_counts_are_refused(bad):
    with pytest.raises(OptionError):
        sphere_directions(bad)


# -- lattice directions --------------------------------------------------------------------------

def cube_symmetries():
    """The 48 signed axis permutations."""
    import itertools

    for order in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            yield np.array(order), np.array(signs)


@pytest.mark.parametrize("n, m, largest", [(1, 26, 1), (26, 26, 1), (100, 98, 2), (290, 290, 3)])
def test_lattice_steps_are_the_primitive_vectors_of_a_cube(n, m, largest):
    steps = lattice_steps(n)
    assert steps.shape == (m, 3) and steps.dtype == np.int64
    assert np.abs(steps).max() == largest
    assert (np.gcd.reduce(np.abs(steps), axis=1) == 1).all()
    assert len(np.unique(steps, axis=0)) == m
    # Every primitive vector of the cube is there: (2M+1)^3 - 1 vectors less the multiples.
    axis = np.arange(-largest, largest + 1)
    every = np.stack(np.meshgrid(axis, axis, axis), -1).reshape(-1, 3)
    assert m == np.count_nonzero(np.gcd.reduce(np.abs(every), axis=1) == 1)


def test_lattice_set_and_weights_have_the_cubes_symmetry():
    directions, weights, steps = ray_directions("lattice", 100)
    key = {tuple(v): w for v, w in zip(steps, weights)}
    for order, signs in cube_symmetries():
        image = steps[:, order] * signs
        assert [key[tuple(v)] for v in image] == list(weights)
    np.testing.assert_allclose(directions, steps / np.linalg.norm(steps, axis=1)[:, None])
    # Antipodal pairs weigh the same, so the weighted directions cancel exactly.
    assert np.abs((weights[:, None] * directions).sum(axis=0)).max() < 1e-12


def test_solid_angle_weights_are_the_voronoi_shares():
    directions, weights, _ = ray_directions("lattice", 100)
    assert weights.sum() == pytest.approx(len(weights), rel=1e-12)
    # The six axis directions are the loneliest (their nearest steps are 26.6 degrees away),
    # the eight body diagonals the most crowded.
    axes = (np.abs(directions) == 1.0).any(axis=1)
    diagonals = np.ptp(np.abs(directions), axis=1) < 1e-12
    assert weights[axes].min() > weights[~axes].max()
    assert weights[diagonals].max() < weights[~diagonals].min()
    # An evenly spread set gets weights near 1.
    even = solid_angle_weights(sphere_directions(100))
    assert 0.9 < even.min() and even.max() < 1.1


def test_weights_make_the_lattice_a_better_sphere_quadrature():
    directions, weights, _ = ray_directions("lattice", 100)
    x, y, z = directions.T
    # Means over the sphere: z^4 -> 1/5, x^2 y^2 -> 1/15.
    for values, exact in ((z**4, 1 / 5), ((x * y) ** 2, 1 / 15)):
        weighted = abs(np.mean(weights * values) - exact)
        plain = abs(np.mean(values) - exact)
        assert weighted < 0.5 * plain


def test_fibonacci_set_is_unweighted_and_exact_in_count():
    directions, weights, steps = ray_directions("fibonacci", 60)
    assert directions.shape == (60, 3) and steps is None
    np.testing.assert_array_equal(weights, 1.0)


@pytest.mark.parametrize("kind", ["octree", "", None])
def test_unknown_direction_sets_are_refused(kind):
    with pytest.raises(OptionError, match="directions must be one of lattice, fibonacci"):
        ray_directions(kind)
