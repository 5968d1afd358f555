"""Stage 14: binding skin vertices to the skeleton (paper §3.4).

A binding is three independent choices, named together ``WEIGHTING-DISTANCE-TARGET`` (for
instance ``shepard-volume-bones``):

weighting
    ``rigid``: each vertex to its one nearest joint, weight 1 (the paper's binding for rigid
    models such as tables and robots). ``smooth``: each vertex to its S nearest joints with the
    paper's weights ``w_j = (D - d_j) / ((S - 1) D)``, ``D`` the sum of the S distances; no
    weight can exceed ``1 / (S - 1)``, so even a vertex in the middle of a bone is shared among
    S joints. ``shepard``: the S nearest joints weighted by inverse distance,
    ``w_j ∝ d_j^-p`` (Shepard's interpolation): a vertex near one bone goes almost wholly to it
    and the weights blend where two bones are about as near, that is about the joints.
distance
    ``euclidean``: the straight-line distance, as in the paper. ``volume``: the distance inside
    the model: the straight one where the straight line stays inside the volume, and otherwise
    the length of the shortest path through the interior voxels, so that a vertex of the left
    leg is far from the right leg however close the legs are.
target
    ``joints``: the distance to each joint's position, as in the paper. ``bones``: the distance
    to the bones from each joint to its children, the weight going to that joint, the bones'
    head. In glTF and Blender a vertex weighted to joint j turns with j's frame, which carries
    the bones from j to its children: the upper arm next to the elbow must follow the shoulder
    joint, not the elbow. A leaf joint, which carries what lies beyond it (the head above the
    neck, the tip of a tail), gets a bone going on past it in its parent bone's direction, as
    long as that bone.

Independently of the three, ``rigid_parts`` binds each separate part of the mesh (an eye, a
button, a robot's limb segment; not the largest part, the body) wholly to one joint when most of
its weight lies on that joint, so that it keeps its shape.

The paper's two bindings are also named ``rigid`` (= ``rigid-euclidean-joints``) and ``smooth``
(= ``smooth-euclidean-joints``). :data:`DEFAULT_BINDING` is the one that matches the artist
weights of the shared rigged models best (``benchmarks/skinning_report.py`` measures every
binding: mean L1 distance between weight vectors, as RigNet reports it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from .errors import InputError, OptionError
from .results import Binding  # the result type lives with the others


# The binding names and defaults live in a light module so the command line starts fast.
from .defaults import (  # noqa: E402
    ALIASES,
    BINDINGS,
    DEFAULT_BINDING,
    DEFAULT_JOINTS_PER_VERTEX,
    DISTANCES,
    TARGETS,
    WEIGHTINGS,
)

#: p, the exponent of the shepard weighting ``w_j ∝ d_j^-p``. Larger is sharper (infinity is
#: rigid); where the nearest bone is at distance r (about the limb's radius), a bone at 1.1 r
#: gets a fifth of its weight and one at 1.5 r one in 650. 16 was the best of 4, 8, 12, 16, 24
#: and 32 on the shared rigged models (the report shows the sweep).
DEFAULT_POWER = 16.0

#: A separate part of the mesh (other than the largest, the body) whose weights lie at least this
#: much on one joint is bound wholly to that joint: an eye, a button, an armour plate, a robot's
#: limb segment keeps its shape instead of bending where two bones blend. On the shared rigged
#: models this helps every model with several parts and changes none of the others.
DEFAULT_RIGID_PARTS = 0.5

#: Weights below this are dropped (and the rest renormalised), so bindings stay sparse.
MIN_WEIGHT = 1e-6

#: Largest dense (interior voxels x joints) table of tentative distances the volume distance may
#: allocate, in bytes.
MAX_TABLE_BYTES = 2**30

#: The volume distance searches this many joints more than it keeps, then re-ranks them.
EXTRA_CANDIDATES = 1

#: A path through the volume no longer than ``(1 + VISIBLE_RATIO) * straight + VISIBLE_VOXELS *
#: voxel_size`` means the straight line stays inside (the 26-neighbour grid path is up to 8%
#: longer than the straight line, and vertices sit up to a voxel from the nearest interior
#: centre): the straight distance is used there, exact, and the path's length elsewhere.
VISIBLE_RATIO = 0.1
VISIBLE_VOXELS = 2.0


def bind(
    model,
    skeleton,
    *,
    method: str = DEFAULT_BINDING,
    joints_per_vertex: int = DEFAULT_JOINTS_PER_VERTEX,
    grid=None,
    voxel_size: float | None = None,
    power: float = DEFAULT_POWER,
    rigid_parts: float | str | None = "auto",
) -> Binding:
    """Bind the skin vertices of ``model`` to the joints of ``skeleton`` (paper §3.4).

    Parameters
    ----------
    model : Model or anything :func:`forcerig.load` reads
        The mesh; the binding is in the order of ``model.input_vertices``.
    skeleton : Skeleton
        Joints in the input's coordinates (``positions`` (j, 3)) and their hierarchy
        (``parents`` (j,), -1 for roots; a forest is accepted). Only ``positions`` and
        ``parents`` are used, so an artist's skeleton binds as well as ours.
    method : str
        One of :data:`BINDINGS`: ``WEIGHTING-DISTANCE-TARGET`` with weighting ``rigid``,
        ``smooth`` or ``shepard``, distance ``euclidean`` or ``volume``, target ``joints`` or
        ``bones`` (see the module docstring), or the paper's ``rigid`` / ``smooth``.
    joints_per_vertex : int
        S, the joints each vertex is bound to by the smooth and shepard weightings (capped at
        the number of joints); S = 1 is rigid. Ignored by ``rigid``.
    grid : Grid, optional
        The model's voxel grid (from :func:`forcerig.voxelize.voxelize`), used by the ``volume``
        distance; made at ``voxel_size`` when not given. Ignored by the ``euclidean`` distance.
    voxel_size : float, optional
        Voxel size for the grid when ``grid`` is not given; default
        :data:`forcerig.defaults.DEFAULT_VOXEL_SIZE`. Ignored by the ``euclidean`` distance.
    power : float
        p of the shepard weighting, > 0 (see :data:`DEFAULT_POWER`). Ignored by the others.
    rigid_parts : float in (0, 1], None or "auto"
        Bind each connected part of the mesh but the largest wholly to one joint when at least
        this share of its vertices' weight lies on that joint (see
        :data:`DEFAULT_RIGID_PARTS`); None binds every vertex on its own, as the paper does.
        ``"auto"`` (the default) is None for the paper's bindings named ``rigid`` and
        ``smooth``, so that they stay the paper's, and :data:`DEFAULT_RIGID_PARTS` otherwise.

    Returns
    -------
    Binding
        ``joints`` (n_in, S) int64 and ``weights`` (n_in, S) float64 (S = 1 for ``rigid``), in
        the order of ``model.input_vertices``; each row from the nearest joint, weights
        non-negative and summing to 1, unused slots joint 0 weight 0.

    Raises
    ------
    OptionError
        Unknown ``method``, ``joints_per_vertex`` not a positive integer, ``power`` not a
        positive number, ``rigid_parts`` not None, "auto" nor in (0, 1], ``grid`` and a different
        ``voxel_size`` both given, or a volume table too large for memory.
    InputError
        The skeleton has no joint, positions of the wrong shape or not finite, or parents that
        are not a forest.

    Notes
    -----
    Distances are measured in the unit cube, between the model's merged vertices and the
    targets; equal distances (a point past the end of a bone is exactly as far from that bone
    as from the child joint there) go to the deeper joint.

    The volume distance: ``g(v, j) = |v - c| + g(c, j)``, where ``c`` is the interior voxel
    centre nearest to ``v`` and ``g(c, j)`` the shortest path over the 26-connected graph of
    interior voxel centres (steps of h, h√2, h√3) from the voxels within one voxel of joint
    j's targets, each seeded with its straight distance to them (a target nowhere near the
    interior is seeded at its nearest interior voxel). The S + 1 nearest joints of every voxel
    are found at once by one Dijkstra search from all targets together that settles each voxel
    at most S + 1 times, once per joint, in order of distance; a joint's front stops at voxels
    that S + 1 nearer joints already hold, which is exact, since any path through such a voxel
    is longer for that joint than for those. Lengths are counted in 1/64 voxel, so the queue is
    a ring of buckets (Dial). Where ``g(v, j) <= 1.1 e + 2 h`` for the straight distance ``e``
    (the grid path is up to 8% longer than a straight line inside), the straight line is taken
    to stay inside and ``e`` is used, exact; elsewhere ``g``. Vertices that reach fewer joints
    (a part of the model holding no joint) use those they reach, and those reaching none use
    the straight distance.

    References
    ----------
    .. [1] Liu, Wu, Ma, Liang, Ouhyoung. Automatic Animation Skeleton Construction Using
       Repulsive Force Field. Pacific Graphics 2003, §3.4 (rigid and smooth binding).
    .. [2] Dijkstra. A note on two problems in connexion with graphs. Numerische Mathematik 1,
       1959 (shortest paths; here multi-source, keeping the S nearest sources of each node).
    .. [3] Dial. Algorithm 360: Shortest-path forest with topological ordering. Communications
       of the ACM 12(11), 1969 (the bucket queue).
    .. [4] Dionne, de Lasa. Geodesic Voxel Binding for Production Character Meshes. SCA 2013
       (skin weights from geodesic distances through a voxelised interior).
    .. [5] Shepard. A two-dimensional interpolation function for irregularly-spaced data.
       ACM National Conference, 1968 (inverse distance weighting).
    """
    from .model import load

    weighting, distance, target = _parse_method(method)
    s = _check_joints_per_vertex(joints_per_vertex)
    power = _check_power(power)
    rigid_parts = _check_rigid_parts(rigid_parts, method)
    model = load(model)
    positions, parents = _check_skeleton(skeleton)
    if distance == "volume":
        _check_grid_options(model, grid, voxel_size)
    n_joints = len(positions)
    k = 1 if weighting == "rigid" else min(s, n_joints)

    points = model.vertices  # merged vertices, unit cube
    joints_unit = model.to_unit(positions)
    a, b, owner = _targets(joints_unit, parents, target)
    # Work with joints renumbered deepest first, so that equal distances (a point past the end
    # of a bone is as far from it as from the child joint there) go to the deeper joint.
    priority = _tie_priority(parents)
    rank = np.empty_like(priority)
    rank[priority] = np.arange(n_joints)
    order = np.argsort(rank[owner], kind="stable")
    a, b, owner = a[order], b[order], rank[owner][order]

    if n_joints == 1:
        index, dist = np.zeros((len(points), 1), dtype=np.int64), np.zeros((len(points), 1))
    elif distance == "euclidean":
        index, dist = _euclidean_nearest(points, a, b, owner, n_joints, k)
    else:
        grid = _grid_for(model, grid, voxel_size)
        index, dist = _volume_nearest(points, a, b, owner, n_joints, k, grid)
    index = priority[index]

    weights = _weights(dist, weighting, power)
    if rigid_parts is not None and model.n_parts > 1:
        index, weights = _rigid_parts(model, index, weights, n_joints, rigid_parts)
    index = np.where(weights > 0, index, 0)
    joints_out = np.ascontiguousarray(index[model.merged_index], dtype=np.int64)
    weights_out = np.ascontiguousarray(weights[model.merged_index], dtype=np.float64)
    return Binding(joints=joints_out, weights=weights_out, method=method)


# --------------------------------------------------------------------------------------------
# Options


def _parse_method(method) -> tuple[str, str, str]:
    if not isinstance(method, str) or method not in BINDINGS:
        raise OptionError(
            f"unknown binding {method!r}; use one of {', '.join(BINDINGS)}"
        )
    weighting, distance, target = ALIASES.get(method, method).split("-")
    return weighting, distance, target


def _check_joints_per_vertex(value) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 1:
        raise OptionError(f"joints_per_vertex must be a positive integer, got {value!r}")
    return int(value)


def _check_power(value) -> float:
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not np.isfinite(value)
        or value <= 0
    ):
        raise OptionError(f"power must be a positive number, got {value!r}")
    return float(value)


def _check_rigid_parts(value, method):
    if isinstance(value, str) and value == "auto":
        return None if method in ALIASES else DEFAULT_RIGID_PARTS
    if value is None:
        return None
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not 0 < value <= 1
    ):
        raise OptionError(f"rigid_parts must be None, 'auto' or a share in (0, 1], got {value!r}")
    return float(value)


def _check_skeleton(skeleton) -> tuple[np.ndarray, np.ndarray]:
    try:
        positions = np.array(skeleton.positions, dtype=np.float64)
        parents = np.array(skeleton.parents, dtype=np.int64)
    except (AttributeError, TypeError, ValueError) as exc:
        raise InputError(f"not a skeleton with positions and parents ({exc})", "skeleton") from None
    if positions.ndim != 2 or positions.shape[1] != 3 or len(positions) == 0:
        raise InputError(f"joint positions must have shape (j, 3), j >= 1, got {positions.shape}", "skeleton")
    if not np.isfinite(positions).all():
        raise InputError("joint positions hold NaN or infinite values", "skeleton")
    j = len(positions)
    if parents.shape != (j,):
        raise InputError(f"parents must have shape ({j},), got {parents.shape}", "skeleton")
    bad = np.flatnonzero((parents < -1) | (parents >= j) | (parents == np.arange(j)))
    if len(bad):
        raise InputError(f"joint {int(bad[0])} has parent {int(parents[bad[0]])}", "skeleton")
    walk = parents.copy()
    for _ in range(j):
        walk = np.where(walk >= 0, parents[np.maximum(walk, 0)], -1)
    if (walk >= 0).any():
        raise InputError("parents hold a cycle", "skeleton")
    return positions, parents


def _check_grid_options(model, grid, voxel_size) -> None:
    from .memory import check_voxel_size
    from .voxelize import Grid

    if grid is not None:
        if not isinstance(grid, Grid):
            raise OptionError(f"grid must be a forcerig.voxelize.Grid, got {type(grid).__name__}")
        if voxel_size is not None and voxel_size != grid.voxel_size:
            raise OptionError(
                f"voxel_size {voxel_size!r} differs from the grid's {grid.voxel_size!r}; give one"
            )
    elif voxel_size is not None:
        check_voxel_size(model, voxel_size)


def _grid_for(model, grid, voxel_size):
    from .defaults import DEFAULT_VOXEL_SIZE
    from .voxelize import voxelize

    if grid is not None:
        return grid
    return voxelize(model, DEFAULT_VOXEL_SIZE if voxel_size is None else voxel_size)


# --------------------------------------------------------------------------------------------
# Targets and distances


def _tie_priority(parents: np.ndarray) -> np.ndarray:
    """Joints from the deepest (then the highest index) to the shallowest: who wins a tie."""
    depth = np.zeros(len(parents), dtype=np.int64)
    walk = parents.copy()
    while (walk >= 0).any():
        depth += walk >= 0
        walk = np.where(walk >= 0, parents[np.maximum(walk, 0)], -1)
    return np.lexsort((-np.arange(len(parents)), -depth)).astype(np.int64)


def _targets(joints: np.ndarray, parents: np.ndarray, target: str):
    """Segments ``a[t]``-``b[t]`` and the joint ``owner[t]`` each belongs to.

    ``joints``: one degenerate segment per joint. ``bones``: a segment from each joint to each
    of its children, and one from each leaf on past it (degenerate for a lone root).
    """
    n = len(joints)
    if target == "joints":
        owner = np.arange(n)
        return joints, joints, owner
    child = np.flatnonzero(parents >= 0)
    head = parents[child]
    leaves = np.setdiff1d(np.arange(n), head)
    # A leaf carries what lies beyond it: its bone goes on past it, in its parent bone's
    # direction and for that bone's length (a point for a joint with no parent).
    tail = joints[leaves].copy()
    has_parent = parents[leaves] >= 0
    tail[has_parent] = 2.0 * joints[leaves[has_parent]] - joints[parents[leaves[has_parent]]]
    owner = np.concatenate([head, leaves])
    return joints[owner], np.concatenate([joints[child], tail]), owner


def _euclidean_nearest(points, a, b, owner, n_joints, k):
    """The k nearest joints of each point by straight-line distance to their targets."""
    return _k_smallest(_owner_distances(points, a, b, owner, n_joints), k)


@numba.njit(cache=True, inline="always")
def _segment_distance2(px, py, pz, a, b, t):
    """Squared distance from ``(px, py, pz)`` to segment ``a[t]``-``b[t]``; where the closest
    point is an end, to that end exactly."""
    ax, ay, az = a[t, 0], a[t, 1], a[t, 2]
    bx, by, bz = b[t, 0], b[t, 1], b[t, 2]
    ex, ey, ez = bx - ax, by - ay, bz - az
    length2 = ex * ex + ey * ey + ez * ez
    u = 0.0
    if length2 > 0.0:
        u = ((px - ax) * ex + (py - ay) * ey + (pz - az) * ez) / length2
    if u <= 0.0:
        dx, dy, dz = px - ax, py - ay, pz - az
    elif u >= 1.0:
        dx, dy, dz = px - bx, py - by, pz - bz
    else:
        dx, dy, dz = px - (ax + u * ex), py - (ay + u * ey), pz - (az + u * ez)
    return dx * dx + dy * dy + dz * dz


@numba.njit(cache=True)
def _owner_distances(points, a, b, owner, n_joints):
    """``(m, n_joints)``: from each point, the distance to the nearest segment of each joint.

    Where the closest point of a segment is an end, the distance is to that end exactly, so
    that it ties exactly with a target at the same point.
    """
    m = points.shape[0]
    out = np.full((m, n_joints), np.inf)
    # Point by point, so that each point's row of ``out`` stays in cache (the minimum over a
    # joint's segments does not depend on their order). The root is monotonic: the nearest
    # segment's squared distance, rooted once, is the least of the rooted distances, to the bit.
    for i in range(m):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        for t in range(a.shape[0]):
            d = _segment_distance2(px, py, pz, a, b, t)
            if d < out[i, owner[t]]:
                out[i, owner[t]] = d
        for o in range(n_joints):
            out[i, o] = np.sqrt(out[i, o])
    return out


@numba.njit(cache=True)
def _owner_distances_of(points, a, b, owner, n_joints, index):
    """``(m, c)``: ``_owner_distances(...)[i, index[i, j]]``, computing only those entries."""
    # The segments of each joint, by a counting sort on the owner.
    start = np.zeros(n_joints + 1, dtype=np.int64)
    for t in range(owner.shape[0]):
        start[owner[t] + 1] += 1
    for o in range(n_joints):
        start[o + 1] += start[o]
    fill = start[:-1].copy()
    segments = np.empty(owner.shape[0], dtype=np.int64)
    for t in range(owner.shape[0]):
        segments[fill[owner[t]]] = t
        fill[owner[t]] += 1
    m, c = index.shape
    out = np.empty((m, c))
    for i in range(m):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        for j in range(c):
            o = index[i, j]
            best = np.inf
            for e in range(start[o], start[o + 1]):
                d = _segment_distance2(px, py, pz, a, b, segments[e])
                if d < best:
                    best = d
            out[i, j] = np.sqrt(best)
    return out


@numba.njit(cache=True)
def _k_smallest(dist, k):
    """Indices and values of the k smallest of each row, nearest first, ties to the lower index.

    Rows with fewer than k finite values are padded with index -1 and distance inf.
    """
    m, n = dist.shape
    index = np.full((m, k), -1, dtype=np.int64)
    value = np.full((m, k), np.inf)
    for i in range(m):
        for j in range(n):
            d = dist[i, j]
            if not d < value[i, k - 1]:
                continue
            slot = k - 1
            while slot > 0 and d < value[i, slot - 1]:
                value[i, slot] = value[i, slot - 1]
                index[i, slot] = index[i, slot - 1]
                slot -= 1
            value[i, slot] = d
            index[i, slot] = j
    return index, value


def _volume_nearest(points, a, b, owner, n_joints, k, grid):
    """The k nearest joints of each point by shortest path through the interior voxels."""
    from scipy.spatial import cKDTree

    n_nodes = grid.n_interior
    if n_nodes == 0:
        return _euclidean_nearest(points, a, b, owner, n_joints, k)
    if n_nodes * n_joints * 8 > MAX_TABLE_BYTES:
        raise OptionError(
            f"volume binding over {n_nodes} interior voxels and {n_joints} joints needs "
            f"{n_nodes * n_joints * 8 / 2**30:.1f} GiB; use a larger voxel_size"
        )
    h = grid.voxel_size
    node_of = np.full(grid.shape, -1, dtype=np.int64)
    node_of[tuple(grid.voxels.T)] = np.arange(n_nodes)
    centers = grid.centers
    trees = []

    def tree():
        # Built only when a query falls outside the few voxels around a point (rare).
        if not trees:
            trees.append(cKDTree(centers))
        return trees[0]

    seed_node, seed_source, seed_dist = _seeds(a, b, owner, n_joints, grid, node_of, centers, tree)
    candidates = min(n_joints, k + EXTRA_CANDIDATES)
    seed_units = np.round(seed_dist / h * UNITS_PER_VOXEL).astype(np.int64)
    near_src, near_units = _k_nearest_sources(
        node_of, grid.voxels.astype(np.int64), seed_node, seed_source, seed_units,
        n_joints, candidates, _tentative_table(n_joints, n_nodes, seed_units),
    )
    near_dist = np.where(near_src >= 0, near_units * (h / UNITS_PER_VOXEL), np.inf)

    gap, voxel = _nearest_centres(points, grid, node_of, tree)
    index = near_src[voxel]
    path = near_dist[voxel] + gap[:, None]
    # Where the path through the volume is about as short as the straight line, the straight
    # line stays inside: use its exact length; elsewhere the path's.
    straight = _owner_distances_of(points, a, b, owner, n_joints, np.maximum(index, 0))
    visible = path <= (1.0 + VISIBLE_RATIO) * straight + VISIBLE_VOXELS * h
    dist = np.where(index < 0, np.inf, np.where(visible, straight, path))
    key = np.where(index < 0, n_joints, index)
    # Re-rank by the new distance, ties to the lower (deeper) joint number.
    index, dist = _rerank(index, dist, key, k)
    lost = index[:, 0] < 0
    if lost.any():
        e_index, e_dist = _euclidean_nearest(points[lost], a, b, owner, n_joints, k)
        index[lost] = e_index
        dist[lost] = e_dist
    index = np.where(index >= 0, index, 0)
    return index, dist


@numba.njit(cache=True)
def _rerank(index, dist, key, k):
    """The first ``k`` of each row of ``index`` and ``dist`` ``(m, c)`` reordered by ``dist``,
    then ``key``, then position: ``np.lexsort((key, dist))`` row by row (a stable insertion
    sort of the few candidates), without the sort's and gathers' temporaries."""
    m, c = index.shape
    out_index = np.empty((m, k), dtype=index.dtype)
    out_dist = np.empty((m, k))
    order = np.empty(c, dtype=np.int64)
    for i in range(m):
        for j in range(c):
            slot = j
            while slot > 0 and (dist[i, j] < dist[i, order[slot - 1]]
                                or (dist[i, j] == dist[i, order[slot - 1]]
                                    and key[i, j] < key[i, order[slot - 1]])):
                order[slot] = order[slot - 1]
                slot -= 1
            order[slot] = j
        for j in range(k):
            out_index[i, j] = index[i, order[j]]
            out_dist[i, j] = dist[i, order[j]]
    return out_index, out_dist


def _seeds(a, b, owner, n_joints, grid, node_of, centers, tree):
    """Interior voxels within one voxel of each joint's targets, at their distance to them
    (``tree()`` gives a ``cKDTree`` of ``centers``, for joints far from the interior).

    Seeding the whole one-voxel tube around a target, at exact straight distances (rather than
    only the voxels it passes through) keeps the volume distance close to the straight one near
    the targets, so that ties between a bone and the joint at its end stay ties.
    """
    h = grid.voxel_size
    length = np.linalg.norm(b - a, axis=1)
    n_samples = np.ceil(length / (0.5 * h)).astype(np.int64) + 1
    seg = np.repeat(np.arange(len(a)), n_samples)
    first = np.repeat(np.cumsum(n_samples) - n_samples, n_samples)
    u = (np.arange(len(seg)) - first) / np.maximum(n_samples[seg] - 1, 1)
    samples = a[seg] + u[:, None] * (b[seg] - a[seg])
    around = np.array(
        [(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)], dtype=np.int64
    )
    vox = (grid.voxel_of(samples)[:, None, :] + around[None, :, :]).reshape(-1, 3)
    seg = np.repeat(seg, len(around))
    valid = ((vox >= 0) & (vox < np.asarray(grid.shape))).all(axis=1)
    vox, seg = vox[valid], seg[valid]
    node = node_of[vox[:, 0], vox[:, 1], vox[:, 2]]
    inside = node >= 0
    node, seg = node[inside], seg[inside]
    d = np.linalg.norm(centers[node] - _closest_on_segment(centers[node], a[seg], b[seg]), axis=1)
    near = d <= h
    node, seg, d = node[near], seg[near], d[near]
    src = owner[seg]
    # Joints none of whose targets come near the interior: seed their nearest interior voxel.
    reached = np.zeros(n_joints, dtype=bool)
    reached[src] = True
    missing = np.flatnonzero(~reached)
    if len(missing):
        lost = np.flatnonzero(np.isin(owner, missing))
        lost_seg = np.repeat(lost, 9)
        t = np.tile(np.linspace(0.0, 1.0, 9), len(lost))
        probe = a[lost_seg] + t[:, None] * (b[lost_seg] - a[lost_seg])
        gap, nearest = tree().query(probe)
        extra_node, extra_src, extra_d = [], [], []
        for j in missing:
            mine = np.flatnonzero(owner[lost_seg] == j)
            best = mine[np.argmin(gap[mine])]
            extra_node.append(nearest[best])
            extra_src.append(j)
            extra_d.append(gap[best])
        node = np.concatenate([node, np.array(extra_node, dtype=np.int64)])
        src = np.concatenate([src, np.array(extra_src, dtype=np.int64)])
        d = np.concatenate([d, np.array(extra_d, dtype=np.float64)])
    # One seed per (joint, voxel), at the least distance.
    key = src * len(centers) + node
    order = np.lexsort((d, key))
    key, d = key[order], d[order]
    keep = np.r_[True, key[1:] != key[:-1]]
    key, d = key[keep], d[keep]
    return key % len(centers), key // len(centers), d


def _nearest_centres(points, grid, node_of, tree):
    """``cKDTree(grid.centers).query(points)``, the same distances and indices, found by
    searching the voxels around each point (:func:`_nearest_by_shells`); points with a tie or
    no interior voxel near them are left to the tree."""
    gap, voxel = _nearest_by_shells(np.ascontiguousarray(points, dtype=np.float64),
                                    grid.origin, float(grid.voxel_size), node_of, grid.centers,
                                    _NEAREST_SHELLS)
    rest = np.flatnonzero(voxel < 0)
    if len(rest):
        gap[rest], voxel[rest] = tree().query(points[rest])
    return gap, voxel


#: :func:`_nearest_by_shells` searches this many shells of voxels around a point before it
#: leaves the point to the tree (a vertex of a part holding no interior voxel).
_NEAREST_SHELLS = 3


@numba.njit(cache=True)
def _nearest_by_shells(points, origin, h, node_of, centers, max_shell):
    """Nearest interior voxel centre of each point, searching shells of voxels outwards.

    Distances are computed as ``cKDTree`` computes them (squared differences summed in axis
    order, then the root), so they are the same to the bit. A centre in shell ``r + 1`` or
    beyond lies at least ``(r + 1/2) h`` from a point in the middle voxel, so the search stops
    once the best squared distance is below that. Where two centres tie for nearest, or none
    is found within ``max_shell`` shells, the point gets index -1.
    """
    m = points.shape[0]
    nx, ny, nz = node_of.shape
    gap = np.empty(m)
    index = np.full(m, -1, dtype=np.int64)
    for p in range(m):
        x, y, z = points[p, 0], points[p, 1], points[p, 2]
        ci = min(max(int(np.floor((x - origin[0]) / h)), 0), nx - 1)
        cj = min(max(int(np.floor((y - origin[1]) / h)), 0), ny - 1)
        ck = min(max(int(np.floor((z - origin[2]) / h)), 0), nz - 1)
        best = np.inf
        best_node = -1
        tie = False
        for r in range(max_shell + 1):
            for i in range(max(ci - r, 0), min(ci + r, nx - 1) + 1):
                for j in range(max(cj - r, 0), min(cj + r, ny - 1) + 1):
                    for k in range(max(ck - r, 0), min(ck + r, nz - 1) + 1):
                        if max(abs(i - ci), abs(j - cj), abs(k - ck)) != r:
                            continue
                        node = node_of[i, j, k]
                        if node < 0:
                            continue
                        dx = x - centers[node, 0]
                        dy = y - centers[node, 1]
                        dz = z - centers[node, 2]
                        d = dx * dx
                        d += dy * dy
                        d += dz * dz
                        if d < best:
                            best = d
                            best_node = node
                            tie = False
                        elif d == best:
                            tie = True
            bound = (r + 0.5) * h
            if best_node >= 0 and best < bound * bound * (1.0 - 1e-9):
                if not tie:
                    gap[p] = np.sqrt(best)
                    index[p] = best_node
                break
    return gap, index


def _closest_on_segment(p, a, b):
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.einsum("ij,ij->i", p - a, ab) / length2
    u = np.where(length2 > 0, np.clip(np.nan_to_num(u), 0.0, 1.0), 0.0)
    closest = a + u[:, None] * ab
    closest = np.where((u >= 1.0)[:, None], b, closest)
    return np.where((u <= 0.0)[:, None], a, closest)


#: The volume distance counts lengths in 1/UNITS_PER_VOXEL of a voxel (bucket-queue Dijkstra):
#: grid steps of 1, sqrt(2) and sqrt(3) voxels are then exact to 0.4%.
UNITS_PER_VOXEL = 64

#: A grid step's length in units, by its squared length in voxels (1, 2, 3), rounded as
#: ``np.round`` does; a table, so the search kernel compiles no rounding (seconds on a first
#: run).
_STEP_UNITS = np.round(UNITS_PER_VOXEL * np.sqrt(np.arange(4.0))).astype(np.int64)


def _tentative_table(n_sources, n_nodes, seed_units):
    """The table of tentative lengths for :func:`_k_nearest_sources`, of
    :func:`_tentative_dtype`, filled with its largest value."""
    dtype = _tentative_dtype(n_nodes, seed_units)
    return np.full((n_sources, n_nodes), np.iinfo(dtype).max, dtype=dtype)


def _tentative_dtype(n_nodes, seed_units):
    """int32 when every length fits (a shortest path visits each node once, each step at most
    a voxel's diagonal), as on every grid but the largest that fit in memory; else int64."""
    step = int(np.ceil(UNITS_PER_VOXEL * np.sqrt(3)))
    longest = int(seed_units.max(initial=0)) + n_nodes * step
    return np.int32 if longest < np.iinfo(np.int32).max - 2 else np.int64


@intrinsic
def _prefetch(typingctx, array, i, j):
    """Ask the CPU to fetch ``array[i, j]`` (``array[i]`` if 1-D; ``j`` then unused) into its
    caches, and go on without waiting.

    LLVM's ``llvm.prefetch`` (for a read, into every cache level): a hint only, which changes
    no value and cannot fault.
    """

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        inds = [context.cast(builder, args[1 + axis], signature.args[1 + axis], types.intp)
                for axis in range(aryty.ndim)]
        ptr = cgutils.get_item_pointer2(
            context, builder, data=ary.data, shape=cgutils.unpack_tuple(builder, ary.shape),
            strides=cgutils.unpack_tuple(builder, ary.strides), layout=aryty.layout,
            inds=inds, wraparound=False, boundscheck=False,
        )
        byte_ptr = ir.IntType(8).as_pointer()
        int32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [byte_ptr, int32, int32, int32])
        # Named by llvmlite for its pointer kind: llvm.prefetch.p0 (opaque) or .p0i8 (typed).
        fn = builder.module.declare_intrinsic("llvm.prefetch", [byte_ptr], fnty)
        builder.call(fn, [builder.bitcast(ptr, byte_ptr), int32(0), int32(3), int32(1)])
        return context.get_dummy_value()

    return types.void(array, i, j), codegen


#: How many entries of a bucket ahead of the one it settles the volume search asks for that
#: entry's node data (nut's search: 0.085 s without, 0.075 s with; 4 to 16 all do as well).
PREFETCH_AHEAD = 8


@numba.njit(cache=True)
def _queue(bucket, fill, cap, slot, key):
    """Append ``key`` to ring bucket ``slot``, doubling every bucket's capacity when full."""
    if fill[slot] == cap:
        grown = np.empty((bucket.shape[0], 2 * cap), dtype=np.int64)
        # Element by element: numba's 2-D slice assignment costs seconds to compile.
        for row in range(bucket.shape[0]):
            for column in range(cap):
                grown[row, column] = bucket[row, column]
        bucket = grown
        cap *= 2
    bucket[slot, fill[slot]] = key
    fill[slot] += 1
    return bucket, cap


@numba.njit(cache=True)
def _grown(bucket, cap):
    """``bucket`` ``(ring, cap)`` copied into one of twice the capacity."""
    grown = np.empty((bucket.shape[0], 2 * cap), dtype=np.int64)
    # Element by element: numba's 2-D slice assignment costs seconds to compile.
    for row in range(bucket.shape[0]):
        for column in range(cap):
            grown[row, column] = bucket[row, column]
    return grown


@numba.njit(cache=True)
def _k_nearest_sources(node_of, voxels, seed_node, seed_source, seed_units, n_sources, k,
                       best):
    """Dijkstra from all sources at once, settling each node for at most k sources.

    Lengths are integers (see :data:`UNITS_PER_VOXEL`), so the queue is a ring of buckets, one
    per length (Dial's algorithm): every push and pop is O(1). Entries of one bucket are taken
    first in, first out, which is deterministic.

    ``best`` ``(n_sources, n)``, filled with its dtype's largest value, holds the tentative
    lengths per source, source-major (a settled node's neighbours are close in memory); below
    -1: queued seed; -1: settled. int32 (see :func:`_tentative_table`) halves the memory the
    search walks through at random, which is what it spends its time on.

    Returns ``(n, k)`` source indices (-1 where fewer than k reach the node) and lengths in
    units (-1 there), nearest first.
    """
    n = voxels.shape[0]
    nx, ny, nz = node_of.shape
    near_src = np.full((n, k), -1, dtype=np.int64)
    near_len = np.full((n, k), -1, dtype=np.int64)
    count = np.zeros(n, dtype=np.int32)
    offsets = np.empty((26, 3), dtype=np.int64)
    steps = np.empty(26, dtype=np.int64)
    m = 0
    for di in range(-1, 2):
        for dj in range(-1, 2):
            for dk in range(-1, 2):
                if di == 0 and dj == 0 and dk == 0:
                    continue
                offsets[m, 0] = di
                offsets[m, 1] = dj
                offsets[m, 2] = dk
                steps[m] = _STEP_UNITS[di * di + dj * dj + dk * dk]
                m += 1
    neighbours = np.full((n, 26), -1, dtype=np.int32)
    for v in range(n):
        i = voxels[v, 0]
        j = voxels[v, 1]
        l = voxels[v, 2]
        for o in range(26):
            ii = i + offsets[o, 0]
            jj = j + offsets[o, 1]
            ll = l + offsets[o, 2]
            if 0 <= ii < nx and 0 <= jj < ny and 0 <= ll < nz:
                neighbours[v, o] = node_of[ii, jj, ll]
    longest_seed = 0
    for t in range(seed_node.shape[0]):
        longest_seed = max(longest_seed, seed_units[t])
    # Entries pending in the ring all lie within [current, current + ring), so each bucket
    # holds entries of a single length: only their (source, node) key is stored.
    ring = longest_seed + _STEP_UNITS[3] + 1
    cap = 64
    bucket = np.empty((ring, cap), dtype=np.int64)
    fill = np.zeros(ring, dtype=np.int64)
    pending = 0
    for t in range(seed_node.shape[0]):
        v = seed_node[t]
        s = seed_source[t]
        if seed_units[t] < best[s, v]:
            best[s, v] = seed_units[t]
    for t in range(seed_node.shape[0]):
        v = seed_node[t]
        s = seed_source[t]
        length = seed_units[t]
        if best[s, v] != length:
            continue
        best[s, v] = -2 - length  # queued once
        bucket, cap = _queue(bucket, fill, cap, length % ring, (s << 32) | v)
        pending += 1
    for t in range(seed_node.shape[0]):
        v = seed_node[t]
        s = seed_source[t]
        if best[s, v] < -1:
            best[s, v] = -2 - best[s, v]
    current = 0
    here = 0  # current % ring, kept without a division
    full = 0
    e = 0  # the next entry of bucket ``here`` (kept across a regrowth)
    while pending > 0 and full < n:
        d = current
        size = fill[here]  # no push lands in this bucket while it is taken (steps < ring)
        # The buckets are grown here, between settles, never inside the settling loop: with
        # the array rebound in that loop, numba's code for the loop ran 2.5 times slower (nut,
        # 0.21 s against 0.085 s). A settle pushes at most 26 entries, all into the buckets
        # one step length ahead, so ``room`` more pushes are safe before the next check.
        room = cap - 26
        for length in range(1, 4):
            slot = here + _STEP_UNITS[length]
            if slot >= ring:
                slot -= ring
            room = min(room, cap - 26 - fill[slot])
        pushed = 0
        grow = False
        while e < size and full < n:
            if pushed > room:
                grow = True
                break
            if e + PREFETCH_AHEAD < size:
                # The node data of an entry soon to come (a handful of cache lines, anywhere
                # in memory), fetched while this one settles rather than when it is reached.
                ahead = bucket[here, e + PREFETCH_AHEAD]
                _prefetch(best, ahead >> 32, ahead & 0xFFFFFFFF)
                _prefetch(count, ahead & 0xFFFFFFFF, 0)
                _prefetch(neighbours, ahead & 0xFFFFFFFF, 0)
                _prefetch(neighbours, ahead & 0xFFFFFFFF, 25)
                _prefetch(near_src, ahead & 0xFFFFFFFF, 0)
                _prefetch(near_len, ahead & 0xFFFFFFFF, 0)
            key = bucket[here, e]
            e += 1
            s = key >> 32
            v = key & 0xFFFFFFFF
            if d != best[s, v] or count[v] >= k:
                continue
            near_src[v, count[v]] = s
            near_len[v, count[v]] = d
            count[v] += 1
            if count[v] == k:
                full += 1
            best[s, v] = -1  # settled
            for o in range(26):
                u = neighbours[v, o]
                if u < 0 or count[u] >= k:
                    continue
                nd = d + steps[o]
                if nd < best[s, u]:
                    best[s, u] = nd
                    slot = here + steps[o]
                    if slot >= ring:
                        slot -= ring
                    bucket[slot, fill[slot]] = (s << 32) | u
                    fill[slot] += 1
                    pushed += 1
        pending += pushed
        if grow:
            bucket = _grown(bucket, cap)
            cap *= 2
            continue  # the same bucket, from entry e on
        pending -= size
        fill[here] = 0
        e = 0
        current += 1
        here += 1
        if here == ring:
            here = 0
    return near_src, near_len


# --------------------------------------------------------------------------------------------
# Weights


def _rigid_parts(model, index, weights, n_joints, share):
    """Bind every part but the largest wholly to its main joint where that holds ``share``.

    ``index``, ``weights``: ``(m, k)`` over the merged vertices. A part's main joint is the one
    with the largest sum of its vertices' weights (ties to the lower index); the largest part
    is the one with the most vertices (ties to the first).
    """
    part = np.full(len(model.vertices), -1, dtype=np.int64)
    part[model.faces.ravel()] = np.repeat(model.part, 3)
    used = np.flatnonzero(part >= 0)
    size = np.bincount(part[used], minlength=model.n_parts)
    total = np.zeros((model.n_parts, n_joints))
    np.add.at(total, (np.repeat(part[used], index.shape[1]), index[used].ravel()), weights[used].ravel())
    main = total.argmax(axis=1)
    rigid = total[np.arange(model.n_parts), main] >= share * size
    rigid[int(size.argmax())] = False
    if not rigid.any():
        return index, weights
    index, weights = index.copy(), weights.copy()
    rows = used[rigid[part[used]]]
    index[rows] = 0
    index[rows, 0] = main[part[rows]]
    weights[rows] = 0.0
    weights[rows, 0] = 1.0
    return index, weights


def _weights(dist: np.ndarray, weighting: str, power: float) -> np.ndarray:
    """Weights ``(m, k)`` from the distances ``(m, k)`` to each vertex's k nearest joints,
    nearest first (inf: a joint the vertex does not reach; the first is always finite).

    ``rigid``: 1 on the nearest. ``smooth``: the paper's ``(D - d_j) / ((c - 1) D)`` over the
    ``c <= k`` joints the vertex reaches; ``c = 1`` gives 1, and ``D = 0`` (the vertex on each
    of its joints) ``1 / c`` each. ``shepard``: ``(d_1 / d_j)^p``, normalised; a vertex at
    distance 0 from some joints shares its weight equally among those. Weights below
    :data:`MIN_WEIGHT` are then dropped and the rest renormalised.
    """
    m, k = dist.shape
    weights = np.zeros((m, k))
    if weighting == "rigid" or k == 1:
        weights[:, 0] = 1.0
        return weights
    finite = np.isfinite(dist)
    if weighting == "shepard":
        nearest = dist[:, :1]
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(finite, nearest / np.where(finite, dist, 1.0), 0.0)
        ratio = np.where(nearest == 0, (dist == 0).astype(np.float64), ratio)
        weights = ratio**power
    else:
        count = finite.sum(axis=1)
        d = np.where(finite, dist, 0.0)
        total = d.sum(axis=1)
        several = (count > 1) & (total > 0)
        weights[several] = np.where(
            finite[several],
            (total[several, None] - d[several])
            / ((count[several, None] - 1) * total[several, None]),
            0.0,
        )
        single = count == 1
        weights[single, 0] = 1.0
        at_joint = (count > 1) & (total == 0)
        weights[at_joint] = np.where(finite[at_joint], 1.0 / count[at_joint, None], 0.0)
    weights /= weights.sum(axis=1, keepdims=True)
    weights[weights < MIN_WEIGHT] = 0.0
    weights /= weights.sum(axis=1, keepdims=True)
    return weights
