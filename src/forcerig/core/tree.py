"""Joint hierarchies as parent arrays: the one ordering every reader of rig files needs."""

from __future__ import annotations

import heapq

import numpy as np


def parents_first(parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Order a forest of joints so that every parent comes before its children.

    Among the joints whose parent is already placed, the smallest index comes first, so an
    order that already puts parents first is kept as it is.

    Parameters
    ----------
    parents : (j,) int
        Parent of each joint, -1 for a root.

    Returns
    -------
    order : (k,) int64
        Old indices in the new order; ``k < j`` when some joints sit on a cycle (no root above
        them), which callers report as an error.
    new_parents : (k,) int64
        The parents renumbered into the new order, -1 for roots.
    """
    parents = np.asarray(parents, dtype=np.int64)
    children: list[list[int]] = [[] for _ in parents]
    heap = []
    for joint, parent in enumerate(parents):
        if parent < 0:
            heap.append(joint)
        else:
            children[int(parent)].append(joint)
    heapq.heapify(heap)
    order = []
    while heap:
        joint = heapq.heappop(heap)
        order.append(joint)
        for child in children[joint]:
            heapq.heappush(heap, child)
    order = np.array(order, dtype=np.int64)
    new_index = np.full(len(parents), -1, dtype=np.int64)
    new_index[order] = np.arange(len(order))
    kept = parents[order]
    new_parents = np.where(kept >= 0, new_index[np.maximum(kept, 0)], -1)
    return order, new_parents
