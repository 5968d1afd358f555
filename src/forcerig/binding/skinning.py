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

Independently of the three, ``diffusion`` spreads the weights along the surface by heat flow
(:mod:`forcerig.binding.bone_heat`, after Baran and Popović's bone heat), so that they blend smoothly
over the skin and never jump across a gap between two limbs, and ``rigid_parts`` binds each separate part of the mesh (an eye, a
button, a robot's limb segment; not the largest part, the body) wholly to one joint when most of
its weight lies on that joint, so that it keeps its shape.

The paper's two bindings are also named ``rigid`` (= ``rigid-euclidean-joints``) and ``smooth``
(= ``smooth-euclidean-joints``). :data:`DEFAULT_BINDING` is the one that matches the artist
weights of the shared rigged models best (``benchmarks/skinning_report.py`` measures every
binding: mean L1 distance between weight vectors, as RigNet reports it), with the exponent and
the diffusion chosen under cross-validation grouped by source pack on the 62 artist-rigged
models (``benchmarks/skin_crossval.py``).
"""

from __future__ import annotations

import numpy as np

from .bone_distance import euclidean_nearest, volume_nearest
# The binding names and defaults live in a light module so the command line starts fast; the
# choices are re-exported here beside the function that takes them.
from ..core.defaults import (ALIASES, BINDINGS, DEFAULT_BINDING, DEFAULT_JOINTS_PER_VERTEX,  # noqa: F401
                             DISTANCES, MAX_DIFFUSED_ENTRIES, TARGETS, WEIGHTINGS)
from ..core.errors import InputError, OptionError
from ..core.results import Binding  # the result type lives with the others

#: p, the exponent of the shepard weighting ``w_j ∝ d_j^-p``. Larger is sharper (infinity is
#: rigid); where the nearest bone is at distance r (about the limb's radius), a bone at 1.1 r
#: gets a tenth of its weight and one at 1.5 r one in 17000, before the diffusion
#: (:data:`DEFAULT_DIFFUSION`) blends them along the surface. Chosen with the diffusion under
#: grouped cross-validation on the 62 artist-rigged models (``benchmarks/skin_crossval.py``):
#: of 8, 12, 16 and 24, with diffusion, 24 has the lowest median skin L1 over all 62.
DEFAULT_POWER = 24.0

#: A separate part of the mesh (other than the largest, the body) whose weights lie at least this
#: much on one joint is bound wholly to that joint: an eye, a button, an armour plate, a robot's
#: limb segment keeps its shape instead of bending where two bones blend. On the shared rigged
#: models this helps every model with several parts and changes none of the others.
DEFAULT_RIGID_PARTS = 0.5

#: c of the diffusion of the weights along the surface (:func:`forcerig.binding.bone_heat.diffuse`):
#: heat flow with contact ``c / d²`` to the given weights, ``d`` the distance to the nearest
#: bone; None leaves the weights as weighted. Chosen with :data:`DEFAULT_POWER` under 5-fold
#: cross-validation grouped by source pack on the 62 artist-rigged models, from None, 2, 4, 8
#: and 16 (``benchmarks/skin_crossval.py``): median skin L1 against the artists' weights, on
#: their skeletons, out of fold, 0.545 -> 0.500 over the 62 (rigged 0.443 -> 0.450, rigged_cc0
#: 0.550 -> 0.499, rigged_more 0.556 -> 0.537; today's binding with its exponent chosen the
#: same way: 0.459, 0.549, 0.543, 0.539); this setting, chosen on all 62: 0.444, 0.498, 0.540,
#: 0.495. Searching every weighting, distance and rigid-parts setting the same way does worse
#: out of fold (0.547: ``--grid small``; folds pick settings that fail on the other packs), so
#: only the exponent and the diffusion are chosen. It costs 9-37 ms a bind on the benchmark
#: meshes (``benchmarks/bench_bind.py``).
DEFAULT_DIFFUSION = 8.0

#: Weights below this are dropped (and the rest renormalised), so bindings stay sparse.
MIN_WEIGHT = 1e-6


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
    diffusion: float | str | None = "auto",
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
        S, the joints each vertex is bound to by the smooth and shepard weightings and after a
        diffusion (capped at the number of joints); S = 1 is rigid. Ignored by ``rigid``
        without diffusion.
    grid : Grid, optional
        The model's voxel grid (from :func:`forcerig.voxels.voxelize.voxelize`), used by the ``volume``
        distance; made at ``voxel_size`` when not given. Ignored by the ``euclidean`` distance.
    voxel_size : float, optional
        Voxel size for the grid when ``grid`` is not given; default
        :data:`forcerig.core.defaults.DEFAULT_VOXEL_SIZE`. Ignored by the ``euclidean`` distance.
    power : float
        p of the shepard weighting, > 0 (see :data:`DEFAULT_POWER`). Ignored by the others.
    rigid_parts : float in (0, 1], None or "auto"
        Bind each connected part of the mesh but the largest wholly to one joint when at least
        this share of its vertices' weight lies on that joint (see
        :data:`DEFAULT_RIGID_PARTS`); None binds every vertex on its own, as the paper does.
        ``"auto"`` (the default) is None for the paper's bindings named ``rigid`` and
        ``smooth``, so that they stay the paper's, and :data:`DEFAULT_RIGID_PARTS` otherwise.
    diffusion : float > 0, None or "auto"
        Spread the weights along the surface by heat diffusion with contact ``c / d²`` to
        them, c this value (:func:`forcerig.binding.bone_heat.diffuse`; see
        :data:`DEFAULT_DIFFUSION`), before the rigid parts; None keeps the weighting's own.
        With the ``rigid`` weighting this is Baran and Popović's bone heat. ``"auto"`` (the
        default) is None for the paper's bindings and wherever one joint per vertex is kept
        (the ``rigid`` weighting, S = 1), and :data:`DEFAULT_DIFFUSION` otherwise, up to
        :data:`MAX_DIFFUSED_ENTRIES` vertices times joints.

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
        positive number, ``rigid_parts`` not None, "auto" nor in (0, 1], ``diffusion`` not
        None, "auto" nor a positive number, ``grid`` and a different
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
    .. [6] Baran, Popović. Automatic Rigging and Animation of 3D Characters. SIGGRAPH 2007, §4
       (bone heat: weights diffused along the surface).
    """
    from ..io.model import load

    weighting, distance, target = _parse_method(method)
    s = _check_joints_per_vertex(joints_per_vertex)
    power = _check_power(power)
    rigid_parts = _check_rigid_parts(rigid_parts, method)
    automatic = isinstance(diffusion, str) and diffusion == "auto"
    diffusion = _check_diffusion(diffusion, method, s)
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
        index, dist = euclidean_nearest(points, a, b, owner, n_joints, k)
    else:
        grid = _grid_for(model, grid, voxel_size)
        index, dist = volume_nearest(points, a, b, owner, n_joints, k, grid)
    index = priority[index]

    weights = _weights(dist, weighting, power)
    if automatic and not diffuses_automatically(len(points), n_joints):
        diffusion = None
    if diffusion is not None and n_joints > 1:
        from .bone_heat import diffuse

        index, weights = diffuse(points, model.faces, index, weights, dist[:, 0], n_joints,
                                 min(s, n_joints), diffusion)
        weights = _sparse(weights)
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


def diffuses_automatically(n_vertices: int, n_joints: int) -> bool:
    """Whether ``diffusion="auto"`` diffuses a binding of this size (see
    :data:`MAX_DIFFUSED_ENTRIES`)."""
    return n_vertices * n_joints <= MAX_DIFFUSED_ENTRIES


def _check_diffusion(value, method, joints_per_vertex):
    if isinstance(value, str) and value == "auto":
        rigid = ALIASES.get(method, method).startswith("rigid-") or joints_per_vertex == 1
        return None if method in ALIASES or rigid else DEFAULT_DIFFUSION
    if value is None:
        return None
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not np.isfinite(value)
        or value <= 0
    ):
        raise OptionError(f"diffusion must be None, 'auto' or a positive number, got {value!r}")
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
    from ..core.memory import check_voxel_size
    from ..voxels.voxelize import Grid

    if grid is not None:
        if not isinstance(grid, Grid):
            raise OptionError(f"grid must be a forcerig.voxels.voxelize.Grid, got {type(grid).__name__}")
        if voxel_size is not None and voxel_size != grid.voxel_size:
            raise OptionError(
                f"voxel_size {voxel_size!r} differs from the grid's {grid.voxel_size!r}; give one"
            )
    elif voxel_size is not None:
        check_voxel_size(model, voxel_size)


def _grid_for(model, grid, voxel_size):
    from ..core.defaults import DEFAULT_VOXEL_SIZE
    from ..voxels.voxelize import voxelize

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
    return _sparse(weights)


def _sparse(weights: np.ndarray) -> np.ndarray:
    """Rows summing to 1 with weights below :data:`MIN_WEIGHT` dropped and the rest
    renormalised (in place)."""
    weights[weights < MIN_WEIGHT] = 0.0
    weights /= weights.sum(axis=1, keepdims=True)
    return weights
