"""Small numba kernels that several stages share.

They stand in for numpy calls whose numba versions cost seconds to compile (``np.argsort``
pulls in numba's whole sorting library): compiling is what a first run waits for.
"""

from __future__ import annotations

import numba
import numpy as np

#: Bits per digit of :func:`stable_order`'s radix sort: 256 buckets, cheap for a few keys.
_DIGIT_BITS = 8


@numba.njit(cache=True, nogil=True)
def stable_order(keys):
    """The permutation that sorts ``keys`` stably: ``np.argsort(keys, kind="stable")``.

    An LSD radix sort over bytes; every key must lie in ``[0, 2**32)``.

    Parameters
    ----------
    keys : (n,) int

    Returns
    -------
    (n,) int64
    """
    n = len(keys)
    order = np.arange(n)
    spare = np.empty(n, dtype=np.int64)
    count = np.empty((1 << _DIGIT_BITS) + 1, dtype=np.int64)
    mask = (1 << _DIGIT_BITS) - 1
    largest = 0
    for i in range(n):
        largest = max(largest, keys[i])
    shift = 0
    while shift < 32 and (largest >> shift) > 0:
        for b in range(len(count)):
            count[b] = 0
        for i in range(n):
            count[((keys[order[i]] >> shift) & mask) + 1] += 1
        for b in range(1 << _DIGIT_BITS):
            count[b + 1] += count[b]
        for i in range(n):
            digit = (keys[order[i]] >> shift) & mask
            spare[count[digit]] = order[i]
            count[digit] += 1
        order, spare = spare, order
        shift += _DIGIT_BITS
    return order
