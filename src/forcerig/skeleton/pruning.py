"""Clean-up of the chains (paper §3.3, refining the initial skeleton, Figure 2c): spurs,
sheet twigs and clumps of branch joints."""

from __future__ import annotations

import numba
import numpy as np

from .chains import Chain, chain_degrees, join_links
from .graph import ThinnedGraph

# The clean-up's constants. Each is measured on the 62 artist-rigged models by turning it off
# (``benchmarks/ablation.py``, ``benchmarks/quality/ablation.md``; at the defaults the medians
# are CD-J2J 0.0470, 1.33 times the artist's joints, stricter precision 0.625) and on the 19
# unrigged meshes of ``../shared/data/meshes`` (``benchmarks/ablation_meshes.py``).

#: :func:`remove_spurs`' ``sheet_ratio``: a leaf whose :func:`spread_radius` is more than this
#: many times its surface distance lies in a sheet (a tube's end gives about 2-3), and its
#: chain must reach twice as far to count as a limb. 8 left twigs in the bat's wings; 4 also
#: cut three of spot's four legs and an ear of cheburashka. Off: six models change, five for
#: the worse (kaykit_knight CD-J2J 0.064 -> 0.087, kaykit_rogue 0.080 -> 0.090, their joint
#: ratios 1.60 -> 2.05 and 1.45 -> 1.90), worst CD-J2J 0.103 -> 0.106; on the meshes
#: rocker_arm 19 -> 29 joints, spot 19 -> 25, stanford_bunny 15 -> 20, ogre 36 -> 39.
SHEET_RATIO = 6.0

#: Unit; :func:`remove_spurs`' ``min_length`` and :func:`prune_sheet_forks`' ``min_lobe``: leaf
#: chains shorter than this are spurs, which prunes the twigs a thin sheet thins into. Off:
#: three of the 62 change (quaternius_snake and quaternius_velociraptor a little better,
#: quaternius_bird worse), medians unchanged; but the airplane of the meshes gets fans of
#: twigs in both wings, 21 -> 27 joints (``ablation_airplane_min_limb_length.png`` in
#: ``benchmarks/quality``).
MIN_LIMB_LENGTH = 0.06

#: :func:`remove_spurs`' ``protrusion``: a leaf chain (out of sheets) off a thick branch joint
#: is a limb when it reaches more than this many times as far as the body goes the other way
#: (a thinning spur on a blob reaches about as far: at most 1.25 times on nut's corners, 1.53
#: on spot's hind legs). Off: quaternius_trex loses its arms (CD-J2J 0.040 -> 0.046, 1.18 ->
#: 1.04 times the artist's joints), kaykit_knight 0.064 -> 0.062, medians unchanged; on the
#: meshes spot loses its forelegs (19 -> 15 joints, ``ablation_spot_limb_protrusion.png`` in
#: ``benchmarks/quality``), rocker_arm gets 19 -> 23, fertility 36 -> 38.
LIMB_PROTRUSION = 1.4

#: Voxels; :func:`remove_spurs`' and :func:`prune_sheet_forks`' ``min_thickness``: a leaf chain
#: thinner than this all along, its branch joint included, is a twig of a part the voxels
#: cannot tell a limb in (an axe's blade, a wing's membrane); a thin limb off a thick body is
#: kept, since its chain starts in the body. Off: 16 models change, 12 for the worse (dwarf,
#: its axe's blade, CD-J2J 0.058 -> 0.084; robot_expressive 0.076 -> 0.084); CD-B2B 0.0306 ->
#: 0.0313, joint ratio 1.33 -> 1.37, stricter precision 0.625 -> 0.602 (no mesh of
#: ``../shared/data/meshes`` changes). 1.5 also cut the dwarf's fingers.
MIN_LIMB_THICKNESS = 1.0

#: :func:`merge_junctions`' ``ratio``: chains between two branch joints shorter than this times
#: their larger surface distance are contracted, so limbs that meet in a clump of branch
#: points meet in one joint. Off: 13 models change, eight for the worse (quaternius_pug CD-J2J
#: 0.067 -> 0.070, fox 0.038 -> 0.041), medians unchanged but the joint ratio, 1.33 -> 1.34;
#: on the meshes the armadillo's and the cow's joints move.
JUNCTION_RATIO = 1.5

#: :func:`prune_sheet_forks`' ``ratio``: a chain lies in a sheet when nine tenths of its points
#: have a :func:`spread_radius` more than this many times their surface distance (a tube gives
#: 2.2 to 3.6, a sheet ten half-thicknesses up to its half-width). Off: five models change,
#: four for the worse (kaykit_mage CD-J2J 0.103 -> 0.110, quaternius_dolphin 0.039 -> 0.042;
#: quaternius_manta_ray 0.068 -> 0.051 better); joint ratio 1.33 -> 1.35, stricter precision
#: 0.625 -> 0.615, 14 models above twice the artist's joints instead of 13; on the meshes the
#: airplane gets 21 -> 25 joints, the ogre 36 -> 41.
SHEET_FORK_RATIO = 4.0

#: :func:`prune_sheet_forks`' ``balance``: a tail ending in two sheet lobes within this ratio
#: of each other's length (flukes, a tail fin) loses both. Off: three models change, all for
#: the worse (quaternius_dolphin CD-J2J 0.039 -> 0.042, kaykit_mage 0.103 -> 0.110,
#: quaternius_whale_fish_pack 0.042 -> 0.044); on the meshes the ogre gets 36 -> 41 joints.
SHEET_FORK_BALANCE = 0.8


def spread_radius(interior: np.ndarray, voxels: np.ndarray, voxel_size: float,
                  quantile: float = 0.9, n_directions: int = 100) -> np.ndarray:
    """How far the shape extends around each point, measured so that a sheet counts its width.

    From each voxel, walk along ``n_directions`` evenly spread directions until leaving the
    interior, and return the ``quantile`` of the exit distances. A fraction q = 1 - quantile
    of the directions goes farther than this distance D: on a tube of radius r, the directions
    within asin(r/D) of its axis, so D = r / sqrt(2 q) (2.2 r at the default); on a sheet of
    half-thickness t, those within asin(t/D) of its plane, so D = t / q (ten half-thicknesses)
    up to its half-width; on a ball, its radius. The surface distance of the force field, in
    contrast, is a sheet's half-thickness, which makes every twig of a thinned wing look like
    a limb.

    Parameters
    ----------
    interior : (nx, ny, nz) bool
    voxels : (n, 3) int
        Interior voxels to measure from.
    voxel_size : float
    quantile : float
        In (0, 1).
    n_directions : int

    Returns
    -------
    (n,) float64
        Same units as ``voxel_size``.

    References
    ----------
    .. [1] Liu et al. 2003, §3.1 (rays shot radially from interior points), §3.3 (grouping by
       distance to the surface); see the module docstring for why sheets need more.
    """
    from ..field.directions import sphere_directions

    interior = np.ascontiguousarray(interior, dtype=np.bool_)
    voxels = np.ascontiguousarray(np.asarray(voxels, dtype=np.int64).reshape(-1, 3))
    exits = _exit_steps(interior, voxels, sphere_directions(n_directions))
    if len(voxels) == 0:
        return np.zeros(0)
    return np.quantile(exits, quantile, axis=1) * voxel_size


@numba.njit(cache=True)
def _exit_steps(interior, voxels, directions):
    """Distance (in voxels, steps of half a voxel) from each voxel centre out of the interior."""
    nx, ny, nz = interior.shape
    out = np.empty((voxels.shape[0], directions.shape[0]))
    for i in range(voxels.shape[0]):
        for d in range(directions.shape[0]):
            t = 0.0
            while True:
                t += 0.5
                x = int(np.floor(voxels[i, 0] + 0.5 + t * directions[d, 0]))
                y = int(np.floor(voxels[i, 1] + 0.5 + t * directions[d, 1]))
                z = int(np.floor(voxels[i, 2] + 0.5 + t * directions[d, 2]))
                if x < 0 or y < 0 or z < 0 or x >= nx or y >= ny or z >= nz:
                    break
                if not interior[x, y, z]:
                    break
            out[i, d] = t
    return out


def merge_junctions(graph: ThinnedGraph, chains: list, *, ratio: float) -> list:
    """Contract short chains between two branch joints into one junction.

    Where several limbs meet, the thinned curves seldom meet in one voxel: five arms of a star
    meet in two or three branch points a few voxels apart. A chain between two branch joints
    (three or more chains each) shorter than ``ratio`` times the larger surface distance at
    its ends lies inside one ball of the body; it is contracted into its lower-force end, and
    the other chains at the removed end are extended along it. Shortest first, repeated.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    ratio : float
        0 contracts nothing.

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (grouping candidates by surface distance and merging their
       connections, here applied to the branch joints).
    """
    chains = list(chains)
    if ratio <= 0:
        return chains
    while True:
        degree = chain_degrees(chains)
        short = []
        for k, chain in enumerate(chains):
            a, b = chain.start, chain.end
            if a == b or len(chain.path) < 2 or degree[a] < 3 or degree[b] < 3:
                continue
            length = chain.length(graph)
            if length < ratio * max(graph.shortest[a], graph.shortest[b]):
                short.append((length, k))
        if not short:
            return chains
        _, k = min(short)
        chain = chains[k]
        keep, drop = (chain.start, chain.end)
        path = chain.path
        if (graph.force[drop], drop) < (graph.force[keep], keep):
            keep, drop, path = drop, keep, path[::-1]
        merged = []
        for i, other in enumerate(chains):
            if i == k:
                continue
            p = other.path
            start, end = other.start, other.end
            if start == drop:
                p, start = np.concatenate([path, p[1:]]), keep
            if end == drop:
                p, end = np.concatenate([p, path[::-1][1:]]), keep
            merged.append(Chain(int(start), int(end), p))
        chains = join_links(merged)


def remove_spurs(graph: ThinnedGraph, chains: list, *, ratio: float, min_length: float,
                 sheet_ratio: float, protrusion: float, min_thickness: float,
                 spread: np.ndarray | None = None,
                 interior: np.ndarray | None = None) -> list:
    """Remove leaf chains too short to be limbs (spurs of thinning, twigs of thinned sheets).

    A leaf chain from a branch joint b to a leaf l is a spur when
    ``length + shortest[l] < ratio * spread[b]`` (the shape it stands for ends within about
    ``ratio`` times the body's own extent at b: a bump, not a limb) or when
    ``length < min_length``. When the leaf lies inside a sheet, ``spread[l] > sheet_ratio *
    max(shortest[l], voxel)``, the first test uses twice ``ratio``: a curve of a thinned sheet
    stops in the middle of the sheet, where the end rule of thinning let it go, not at a limb's
    tip, and must reach twice as far to count as a limb. A leaf out of sheets whose branch
    joint is thick (surface distance of two voxels or more) is a limb, whatever the first
    test says, when ``|l - b| + shortest[l] > protrusion * e``, with ``e`` how far the
    interior goes from ``b`` straight away from ``l``: a limb sticks out farther than the body
    reaches the other way, while a bump or a box's corner, on a body about as thick either
    side of its medial point, does not (where short legs meet under a long belly, the
    body's extent at their hub is the belly's length, which they do not reach, while they
    reach well past its far side). A leaf chain whose surface distance stays below
    ``min_thickness`` all along, branch joint included, is a twig of a part too thin for the
    voxels to tell a limb in (an axe's blade). Removal repeats, shortest spur first,
    and a branch joint left with two chains joins them into one, so a thin sheet's tree of
    short twigs is pruned down to its few long branches (a wing's tips), as an iterated length
    pruning does.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    ratio : float
        0 turns the radius test off.
    min_length : float
        Unit; 0 turns the length test off.
    spread : (n,) float, optional
        The body's extent at every thinned point (:func:`spread_radius`); the surface
        distance ``graph.shortest`` when not given.
    sheet_ratio : float
        0 (or no ``spread``) turns the sheet test off.
    protrusion : float
        0 (or no ``interior``) turns the protrusion test off.
    interior : (nx, ny, nz) bool, optional
        The grid's interior, which the protrusion test walks.
    min_thickness : float
        Unit; 0 turns the thickness test off.

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (refining the initial skeleton, Figure 2c).
    """
    if ratio <= 0 and min_length <= 0 and min_thickness <= 0:
        return list(chains)
    chains = list(chains)
    extent = graph.shortest if spread is None else np.asarray(spread, dtype=np.float64)
    voxel = graph.voxel_size
    while True:
        degree = chain_degrees(chains)
        spurs = []
        for k, chain in enumerate(chains):
            if len(chain.path) < 2 or chain.start == chain.end:
                continue
            ends = (chain.start, chain.end)
            for leaf, branch in (ends, ends[::-1]):
                if degree[leaf] == 1 and degree[branch] >= 3:
                    length = chain.length(graph)
                    reach = length + graph.shortest[leaf]
                    # A leaf at the skin (a thin foot) has almost no surface distance; a
                    # voxel is the least a sheet's half-thickness can be told from.
                    in_sheet = (spread is not None and sheet_ratio > 0 and extent[leaf]
                                > sheet_ratio * max(graph.shortest[leaf], voxel))
                    # A twig ending inside a sheet must reach twice as far to count as a limb.
                    threshold = (2.0 if in_sheet else 1.0) * ratio * extent[branch]
                    if (reach < threshold and not (
                            protrusion > 0 and interior is not None and not in_sheet
                            and _protrudes(graph, interior, leaf, branch, protrusion))) \
                            or length < min_length \
                            or _flat(graph, chain.path, min_thickness):
                        spurs.append((length, k))
        if not spurs:
            return chains
        _, k = min(spurs)
        chains = join_links([c for i, c in enumerate(chains) if i != k])


def prune_sheet_forks(graph: ThinnedGraph, chains: list, spread: np.ndarray, ratio: float, *,
                      balance: float, min_lobe: float, min_thickness: float,
                      fraction: float = 0.9,
                      interior: np.ndarray | None = None) -> list:
    """Keep one chain of a flat part: of the leaf chains in a sheet that fork from one joint,
    the longest.

    A part thinner than its width (a wing, a fin, a plate) thins to a surface, which the end
    rule of thinning cuts down to a tree of curves wandering in it: a long one along the part
    and twigs off it towards its rim, each ending where its curve became isolated rather
    than at a limb's tip. Each twig is as long as the sheet is wide, so :func:`remove_spurs`
    (which measures the body by its width, :func:`spread_radius`) keeps the longer ones. An
    animator puts one chain along such a part's long direction. A leaf chain lies in a sheet
    when at least ``fraction`` of its points do (their :func:`spread_radius` more than
    ``ratio`` times their surface distance, or a voxel if less; a tube gives 2.2 to 3.6, a
    sheet ten half-thicknesses up to its half-width); where two or more such chains leave
    one branch joint, all but the longest are removed, shortest first, and a branch joint
    left with two chains joins them, so the pruning climbs the sheet's tree (a chain joined
    through the sheet competes at the next fork) until one chain leaves each fork: the
    sheet's longest path from where it meets the body. A limb of tube-like section (a leg, a
    finger, a tail) never counts as a sheet, however flat its neighbours. Where a chain out of
    sheets ends in a fork of about equally long sheet twigs (``balance``), no twig is the
    part's long direction, and all go.

    Parameters
    ----------
    graph : ThinnedGraph
    chains : list of Chain
    spread : (n,) float
        :func:`spread_radius` at every thinned point.
    ratio : float
        0 turns the pruning off.
    fraction : float
        In (0, 1]; the share of a chain's points that must lie in a sheet.
    balance : float
        Where every chain at a fork but one is a sheet twig, that one is not in a sheet, and
        the two longest twigs are within this ratio of each other's length, all the twigs
        are removed at once: the part ends in two equal flat lobes (a tail's flukes), and the
        chain ends at the fork. 0 disables.
    min_lobe : float
        Unit; ``balance`` asks the two longest twigs to be at least this long (shorter twigs
        are left to :func:`remove_spurs`' length test).
    min_thickness : float
        Unit; a chain (or a branch joint) whose surface distance stays below this all along
        lies in a sheet too when at least half of its points have 15 or more interior voxels
        in the 5 x 5 x 5 block around them (a voxel sheet through the block holds 25, a voxel
        line 5 to 10): in a part a voxel or two thick the spread of the stair-stepped voxel
        sheet stays small. 0 (or no ``interior``): only the spread counts.
    interior : (nx, ny, nz) bool, optional
        The grid's interior, for ``min_thickness``.

    Returns
    -------
    list of Chain

    References
    ----------
    .. [1] Liu et al. 2003, §3.3 (refining the initial skeleton); the thinning of §3.3 keeps
       a surface where the shape is thinner than wide, which the paper's rules do not turn
       into one curve.
    """
    chains = list(chains)
    if ratio <= 0 or len(chains) < 2:
        return chains
    flat = np.asarray(spread, dtype=np.float64) > ratio * np.maximum(graph.shortest,
                                                                     graph.voxel_size)
    planar: dict = {}

    def thin_sheet(points):
        # Thinner than min_thickness all along (where the spread of a stair-stepped voxel
        # sheet stays small), and at least half of the points with voxels spreading in two
        # dimensions around them (a tapered lobe, not a thin leg).
        if min_thickness <= 0 or interior is None \
                or graph.shortest[points].max() >= min_thickness:
            return False
        unknown = [int(p) for p in points if int(p) not in planar]
        if unknown:
            planar.update(zip(unknown, _planar(interior, graph.voxels[unknown]).tolist()))
        return 2 * sum(planar[int(p)] for p in points) >= len(points)

    def in_sheet(path):
        return np.count_nonzero(flat[path]) >= fraction * len(path) or thin_sheet(path)

    while True:
        degree = chain_degrees(chains)
        forks: dict = {}
        for k, chain in enumerate(chains):
            if len(chain.path) < 2 or chain.start == chain.end:
                continue
            ends = (chain.start, chain.end)
            for leaf, branch in (ends, ends[::-1]):
                # Twigs fork within the sheet, not from a thicker body (thin legs).
                if degree[leaf] == 1 and degree[branch] >= 3 \
                        and (flat[branch] or thin_sheet([branch])) and in_sheet(chain.path):
                    forks.setdefault(branch, []).append((chain.length(graph), k))
        drop = None
        for branch, leaves in sorted(forks.items()):
            if len(leaves) < 2:
                continue
            leaves.sort()
            if balance > 0 and degree[branch] == len(leaves) + 1 \
                    and leaves[-2][0] >= max(balance * leaves[-1][0], min_lobe):
                twigs = {k for _, k in leaves}
                stem = [c for i, c in enumerate(chains) if i not in twigs
                        and branch in (c.start, c.end) and len(c.path) > 1]
                if stem and not in_sheet(stem[0].path):
                    drop = (0.0, sorted(twigs))
                    break
            if drop is None or leaves[0][0] < drop[0]:
                drop = (leaves[0][0], [leaves[0][1]])
        if drop is None:
            return chains
        gone = set(drop[1])
        chains = join_links([c for i, c in enumerate(chains) if i not in gone])


_BLOCK = np.stack(np.meshgrid(*[np.arange(-2, 3)] * 3, indexing="ij"), -1).reshape(-1, 3)


def _planar(interior: np.ndarray, voxels: np.ndarray, min_count: int = 15) -> np.ndarray:
    """Whether the 5 x 5 x 5 block of voxels around each voxel holds at least ``min_count``
    interior voxels: a one-voxel sheet through it holds 25, a one-voxel line 5 to 10
    (:func:`prune_sheet_forks`)."""
    cells = np.asarray(voxels, dtype=np.int64).reshape(-1, 1, 3) + _BLOCK[None]
    inside = np.all((cells >= 0) & (cells < np.array(interior.shape)), axis=2)
    cells = np.where(inside[..., None], cells, 0)
    hits = interior[cells[..., 0], cells[..., 1], cells[..., 2]] & inside
    return np.count_nonzero(hits, axis=1) >= min_count


def _flat(graph: ThinnedGraph, path: np.ndarray, thickness: float) -> bool:
    """Whether every point of a chain, its ends included, has a surface distance below
    ``thickness`` (:func:`remove_spurs`)."""
    if thickness <= 0:
        return False
    return float(graph.shortest[path].max()) < thickness


def _protrudes(graph: ThinnedGraph, interior: np.ndarray, leaf: int, branch: int,
               factor: float) -> bool:
    """The leaf reaches more than ``factor`` times as far from a thick branch joint as the
    interior goes from it the opposite way (:func:`remove_spurs`)."""
    voxel = graph.voxel_size
    if graph.shortest[branch] < 2 * voxel:
        return False
    away = graph.positions[leaf] - graph.positions[branch]
    distance = float(np.linalg.norm(away))
    if distance == 0.0:
        return False
    back = _exit_steps(interior, graph.voxels[[branch]].astype(np.int64),
                       (-away / distance)[None])[0, 0] * voxel
    return distance + graph.shortest[leaf] > factor * back
