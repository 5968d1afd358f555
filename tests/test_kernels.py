"""Shared numba kernels against the numpy calls they stand in for."""

import numpy as np
import pytest

from forcerig.core.kernels import stable_order


@pytest.mark.parametrize("n, high", [(0, 1), (1, 1), (7, 3), (33, 40), (1000, 2**8),
                                     (5000, 2**20), (3000, 2**32)])
def test_stable_order_is_a_stable_argsort(n, high):
    rng = np.random.default_rng(0)
    keys = rng.integers(0, high, n)
    np.testing.assert_array_equal(stable_order(keys), np.argsort(keys, kind="stable"))


def test_stable_order_keeps_ties_in_input_order():
    keys = np.array([5, 1, 5, 0, 1, 5], dtype=np.int64)
    np.testing.assert_array_equal(stable_order(keys), [3, 1, 4, 0, 2, 5])
