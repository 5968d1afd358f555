"""Chains: the bones of the grouped joints as paths along the thinned points (paper §3.3),
the unit every clean-up pass works on."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import dijkstra

from ..core.compiled import kernel
from .graph import ThinnedGraph


@dataclass(frozen=True, eq=False)
class Chain:
    """A run of thinned points between two joints that are not simple links of a chain.

    Attributes
    ----------
    start, end : int
        Thinned-point indices of the two end joints (equal for a closed loop).
    path : (m,) int64
        Thinned-point indices from ``start`` to ``end`` inclusive.
    """

    start: int
    end: int
    path: np.ndarray

    def length(self, graph: ThinnedGraph) -> float:
        """Length along the path; kept, since the clean-up passes ask again on every round."""
        known = self.__dict__.get("_length")
        if known is not None and known[0] is graph:
            return known[1]
        steps = np.diff(graph.positions[self.path], axis=0)
        value = float(np.linalg.norm(steps, axis=1).sum())
        object.__setattr__(self, "_length", (graph, value))  # a cache, not a field
        return value


@dataclass(frozen=True, eq=False)
class JointGraph:
    """Joints on the thinned points and the bones between them.

    Attributes
    ----------
    joints : (j,) int64
        Thinned-point indices of the joints, ascending.
    edges : (e, 2) int64
        Pairs of positions in ``joints`` (lower first).
    """

    joints: np.ndarray
    edges: np.ndarray


def _paths_between(graph: ThinnedGraph, joints: np.ndarray, edges: np.ndarray) -> list:
    """Shortest thinned path (thinned-point indices) for each joint edge; None where none."""
    if len(edges) == 0:
        return []
    sources = np.unique(edges[:, 0])
    _, predecessors = dijkstra(graph.adjacency, directed=False, indices=joints[sources],
                               return_predecessors=True)
    row_of = {int(s): r for r, s in enumerate(sources)}
    predecessors = predecessors.tolist()  # walked one step at a time: Python ints
    joints = np.asarray(joints).tolist()
    paths = []
    for a, b in np.asarray(edges).tolist():
        pred = predecessors[row_of[a]]
        node, target = joints[b], joints[a]
        path = [node]
        while node != target and node >= 0:
            node = pred[node]
            path.append(node)
        paths.append(np.array(path[::-1], dtype=np.int64) if node >= 0 else None)
    return paths


def chains_of(graph: ThinnedGraph, joint_graph: JointGraph, force: np.ndarray) -> list:
    """Turn bones into chains along the thinned points, dropping chain-link joints.

    A joint with exactly two bones only marks where the shape is thick (a force minimum), not
    where it articulates; such joints are dropped and the bones through them joined into one
    chain, whose joints :func:`place_chain_joints` then puts at bends and at
    regular spacing. A closed ring of such joints keeps its lowest-force joint as both ends.

    Parameters
    ----------
    graph : ThinnedGraph
    joint_graph : JointGraph
    force : (n,) float
        Force at every thinned point (``graph.force``).

    Returns
    -------
    list of Chain
        In a deterministic order. Joints without any bone are chains of one point.

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (connections of the final joints); see the module docstring.
    """
    joints = joint_graph.joints
    edges = joint_graph.edges
    paths = _paths_between(graph, joints, edges)
    j = len(joints)
    degree = np.bincount(edges.ravel(), minlength=j) if len(edges) else np.zeros(j, np.int64)
    degree = degree.tolist()  # the walks below go over Python ints
    edge_list = edges.tolist()
    incident = [[] for _ in range(j)]
    for e, (a, b) in enumerate(edge_list):
        incident[a].append(e)
        incident[b].append(e)

    def oriented(e, frm):
        a, b = edge_list[e]
        path = paths[e]
        if path is None:  # no thinned path (should not happen): a straight bone
            path = np.array([joints[a], joints[b]], dtype=np.int64)
        return (path, int(b)) if frm == a else (path[::-1], int(a))

    chains = []
    used = [False] * len(edges)
    anchors = [i for i in range(j) if degree[i] != 2]
    for i in range(j):
        if degree[i] == 0:
            chains.append(Chain(int(joints[i]), int(joints[i]), np.array([joints[i]])))

    def walk(start, e):
        pieces = []
        node = start
        while True:
            used[e] = True
            path, other = oriented(e, node)
            pieces.append(path if not pieces else path[1:])
            node = other
            if node in anchor_set:
                break
            nxt = [f for f in incident[node] if not used[f]]
            if not nxt:
                break
            e = nxt[0]
        return Chain(int(joints[start]), int(joints[node]), np.concatenate(pieces))

    anchor_set = set(anchors)
    for i in anchors:
        for e in incident[i]:
            if not used[e]:
                chains.append(walk(i, e))
    # Closed rings of chain links: anchor each at its lowest-force joint.
    while not all(used):
        ring_edges = np.flatnonzero(~np.array(used, dtype=bool))
        ring_joints = np.unique(edges[ring_edges].ravel())
        start = int(ring_joints[np.lexsort((ring_joints, force[joints[ring_joints]]))[0]])
        anchor_set.add(start)
        for e in incident[start]:
            if not used[e]:
                chains.append(walk(start, e))
    return chains


def chain_degrees(chains: list) -> dict:
    """How many chains end at each joint (a closed chain counts twice at its joint)."""
    degree: dict = {}
    for chain in chains:
        if len(chain.path) == 1:
            degree.setdefault(chain.start, 0)
            continue
        degree[chain.start] = degree.get(chain.start, 0) + 1
        degree[chain.end] = degree.get(chain.end, 0) + 1
    return degree


def join_links(chains: list) -> list:
    """Join the two chains at every end point that has exactly two (after a removal)."""
    changed = True
    while changed:
        changed = False
        degree = chain_degrees(chains)
        for node, d in sorted(degree.items()):
            if d != 2:
                continue
            at = [k for k, c in enumerate(chains) if len(c.path) > 1 and node in (c.start, c.end)]
            if len(at) != 2:
                continue  # a closed loop through node: it stays its own anchor
            first, second = chains[at[0]], chains[at[1]]
            p = first.path if first.end == node else first.path[::-1]
            q = second.path if second.start == node else second.path[::-1]
            start = first.start if first.end == node else first.end
            end = second.end if second.start == node else second.start
            joined = Chain(int(start), int(end), np.concatenate([p, q[1:]]))
            chains = [c for k, c in enumerate(chains) if k not in at] + [joined]
            changed = True
            break
    return chains


@kernel
def arc_lengths(positions, path):
    """Length along ``path`` (indices into ``positions``) up to each of its points, 0 first:
    ``np.r_[0, np.cumsum(np.linalg.norm(np.diff(positions[path], axis=0), axis=1))]`` to the
    bit (squares summed in axis order, running sum), without five numpy calls per piece."""
    s = np.empty(len(path))
    s[0] = 0.0
    for i in range(len(path) - 1):
        a, b = path[i], path[i + 1]
        dx = positions[b, 0] - positions[a, 0]
        dy = positions[b, 1] - positions[a, 1]
        dz = positions[b, 2] - positions[a, 2]
        s[i + 1] = s[i] + np.sqrt(dx * dx + dy * dy + dz * dz)
    return s
