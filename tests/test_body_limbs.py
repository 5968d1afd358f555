"""The body's interior graph and its limb ends: the compiled kernels against the library calls
and plain loops they stand in for."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from forcerig.body import limbs


def _blob(shape, seed, fill=0.75):
    """A random boolean volume, smoothed into blobs, with one cell of False around it."""
    rng = np.random.default_rng(seed)
    inner = ndimage.binary_opening(rng.random(tuple(s - 2 for s in shape)) < fill)
    box = np.zeros(shape, dtype=bool)
    box[1:-1, 1:-1, 1:-1] = inner
    return box


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_squared_edt_is_scipys_distance_transform_bit_for_bit(seed):
    box = _blob((17, 23, 11), seed)
    exact = ndimage.distance_transform_edt(box)
    assert np.array_equal(np.sqrt(limbs._squared_edt(box).astype(np.float64)), exact)


def test_squared_edt_without_a_border_and_with_empty_lines():
    rng = np.random.default_rng(3)
    box = rng.random((9, 14, 12)) < 0.93
    assert not box.all()
    exact = ndimage.distance_transform_edt(box)
    assert np.array_equal(np.sqrt(limbs._squared_edt(box).astype(np.float64)), exact)
    # One False cell: the squared distance is the squared offset to it, exactly.
    one = np.ones((5, 6, 7), dtype=bool)
    one[1, 4, 2] = False
    i, j, k = np.indices(one.shape)
    assert np.array_equal(limbs._squared_edt(one), (i - 1) ** 2 + (j - 4) ** 2 + (k - 2) ** 2)


def _forward_graph(box, depth_of):
    """The interior graph as interior_of built it before its kernel: the 13 forward offsets'
    edges listed voxel by voxel, to ``coo_matrix(...).tocsr()``."""
    cells = np.argwhere(box)
    n = len(cells)
    lookup = np.full(box.size, -1, dtype=np.int64)
    flat = np.ravel_multi_index(tuple(cells.T), box.shape)
    lookup[flat] = np.arange(n)
    steps = np.ravel_multi_index(tuple((limbs._OFFSETS + 1).T), box.shape) - \
        np.ravel_multi_index((1, 1, 1), box.shape)
    other = lookup[flat[:, None] + steps[None, :]]
    lengths = np.linalg.norm(limbs._OFFSETS, axis=1)
    rows, which = np.nonzero(other >= 0)
    cols = other[rows, which]
    costs = lengths[which] / (0.5 * (depth_of[rows] + depth_of[cols]))
    return coo_matrix((costs, (rows, cols)), shape=(n, n)).tocsr()


@pytest.mark.parametrize("seed", [0, 4])
def test_graph_kernel_searches_as_the_undirected_forward_graph_does(seed):
    box = _blob((14, 18, 10), seed, fill=0.85)
    labels, count = ndimage.label(box, structure=np.ones((3, 3, 3), dtype=bool))
    box = labels == 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    cells = np.argwhere(box)
    depth = ndimage.distance_transform_edt(box)[tuple(cells.T)]
    lookup = np.full(box.shape, -1, dtype=np.int64)
    lookup[tuple(cells.T)] = np.arange(len(cells))
    lengths = np.linalg.norm(limbs._OFFSETS, axis=1)
    indptr, indices, data, forward = limbs._graph_csr(lookup, cells, limbs._OFFSETS, lengths,
                                                      depth)
    n = len(cells)
    ours = csr_matrix((data, indices, indptr), shape=(n, n))
    before = _forward_graph(box, depth)
    # The same edges both ways, the forward ones first in each row.
    assert np.array_equal(ours.toarray(), (before + before.T).toarray())
    assert forward.sum() == before.nnz
    for core in (0, n // 2, n - 1):
        d0, p0 = dijkstra(before, directed=False, indices=core, return_predecessors=True)
        d1, p1 = dijkstra(ours, directed=True, indices=core, return_predecessors=True)
        assert np.array_equal(d0, d1) and np.array_equal(p0, p1)


def _branches_loop(order, predecessor, arc):
    """limb_ends' loop before its kernel."""
    best = [-1] * len(arc)
    out = []
    for v in order:
        if best[v] < 0:
            best[v] = v
        p = predecessor[v]
        if p < 0:
            out.append((best[v], v))
            continue
        if best[p] < 0:
            best[p] = best[v]
        elif arc[best[v]] > arc[best[p]]:
            out.append((best[p], p))
            best[p] = best[v]
        else:
            out.append((best[v], p))
    return out


def test_branches_kernel_is_the_loop_on_a_random_tree_with_ties():
    rng = np.random.default_rng(5)
    n = 400
    parent = np.array([-9999] + [int(rng.integers(0, k)) for k in range(1, n)])
    step = rng.integers(1, 3, size=n).astype(np.float64)   # whole steps: equal lengths tie
    arc = np.zeros(n)
    for v in range(1, n):
        arc[v] = arc[parent[v]] + step[v]
    order = np.argsort(-arc, kind="stable")
    leaf, joint = limbs._branches(order, parent, arc)
    assert list(zip(leaf.tolist(), joint.tolist())) == _branches_loop(order.tolist(),
                                                                    parent.tolist(),
                                                                    arc.tolist())
    # Every leaf of the tree ends exactly one branch.
    leaves = set(range(n)) - set(parent[1:].tolist())
    assert sorted(leaf.tolist()) == sorted(leaves)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_cheapest_tree_is_scipys_dijkstra_tie_for_tie(seed):
    """Whole-number costs on a random graph tie often: the tree must still be scipy's."""
    rng = np.random.default_rng(seed)
    n = 300
    rows = rng.integers(0, n, size=1500)
    cols = rng.integers(0, n, size=1500)
    keep = rows != cols
    costs = rng.integers(1, 4, size=keep.sum()).astype(np.float64)
    graph = coo_matrix((costs, (rows[keep], cols[keep])), shape=(n, n)).tocsr()
    back = graph.T.tocsr()
    for source in (0, 17, n - 1):
        _, directed = dijkstra(graph, directed=True, indices=source, return_predecessors=True)
        ours = limbs._cheapest_tree(graph.indptr.astype(np.int64),
                                    graph.indices.astype(np.int64), graph.data, source)
        assert np.array_equal(ours, directed)
        _, undirected = dijkstra(graph, directed=False, indices=source,
                                 return_predecessors=True)
        both = limbs._both_ways(graph.indptr.astype(np.int64), graph.indices.astype(np.int64),
                                graph.data, back.indptr.astype(np.int64),
                                back.indices.astype(np.int64), back.data)
        assert np.array_equal(limbs._cheapest_tree(*both, source), undirected)


@pytest.mark.parametrize("seed", [0, 1])
def test_nearest_within_is_the_k_d_trees_distance_within_the_radius(seed):
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    points = rng.normal(size=(800, 3)) * np.array([1.0, 2.0, 0.5])
    queries = np.vstack([points[::7] + rng.normal(scale=0.05, size=(115, 3)),
                         rng.uniform(-6.0, 6.0, size=(60, 3))])    # some far from all points
    exact, _ = cKDTree(points).query(queries)
    for radius in (0.03, 0.2, 1.0):
        got = limbs._nearest_within(points, queries, radius)
        assert np.array_equal(got, np.where(exact <= radius, exact, np.inf))
        assert np.isinf(got).any() and np.isfinite(got).any()


def test_mirror_test_tells_a_symmetric_mesh_from_a_lopsided_one():
    rng = np.random.default_rng(7)
    half = rng.uniform(0.0, 1.0, size=(600, 3))
    symmetric = np.vstack([half, half * np.array([-1.0, 1.0, 1.0])])
    left = np.array([1.0, 0.0, 0.0])
    plane, is_symmetric = limbs.mirror_plane_of(symmetric, left)
    assert plane == 0.0 and is_symmetric
    lopsided = np.vstack([half, rng.uniform(-1.0, 0.0, size=(600, 3))])
    assert not limbs.mirror_plane_of(lopsided, left)[1]
