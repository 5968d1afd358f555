"""Orientation: which way is up and which way the model faces, found from the shape and its
curve skeleton (issue "Know the body", item 1), never from a file's convention.

Animals, people and most made things are mirror-symmetric about a plane that holds both
their up and their facing, so the mirror plane is found first (:func:`mirror_plane_of`: the
grid-axis plane of the interior voxels that the skeleton stage measured already, else the
principal plane of highest overlap). Up and front are then the plane's two axes, told apart
and signed by what stands on the floor:

* legs: limb chains of the curve skeleton that leave the mirror plane, run down along the
  candidate up and end at its floor (:func:`leg_ends`); the up with most legs wins;
* without legs (fish, snakes, props), up is the plane's shorter axis (a body lies along its
  length), signed by the paired limbs (fins hang below the body's axis) and by where the
  volume sits against the surface;
* the front is where the soles reach ahead of the shins (toes, paws and hooves point
  forward), or for a body without legs where its volume lies ahead of its surface (a thick
  head, a thin tail and tail fin).

The result names the nearest signed axis as well (``"+Y"``); ``up`` and ``front`` may be given
to override either (the other is then found across it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import OptionError
from ..core.options import parse_axis  # noqa: F401  (re-exported: the body's axes)
from ..skeleton.symmetry import grid_mirror_plane

#: The six signed axes, by name.
AXES = {"+X": (1.0, 0.0, 0.0), "-X": (-1.0, 0.0, 0.0), "+Y": (0.0, 1.0, 0.0),
        "-Y": (0.0, -1.0, 0.0), "+Z": (0.0, 0.0, 1.0), "-Z": (0.0, 0.0, -1.0)}
#: What ``up`` and ``front`` accept: ``auto`` or a signed axis.
AXIS_CHOICES = ("auto",) + tuple(AXES)

#: A direction within this many degrees of a coordinate axis is taken to be that axis (files
#: are modelled along their axes).
SNAP_DEGREES = 8.0
#: A grid-axis mirror plane is kept when its voxels overlap their mirror image this much
#: (intersection over union); below it the principal planes are tried too.
AXIS_PLANE_IOU = 0.75
#: A body this many times longer than it is wide lies in its mirror plane.
ELONGATED = 2.0
#: Legs (fractions of the model's size, its longest extent): a limb end within
#: ``FLOOR`` of the floor, ``OFF_PLANE`` off the mirror plane, its chain descending at least
#: ``LEG_DROP`` mostly along up (its drop at least ``LEG_STEEP`` of its straight length);
#: limb ends closer than ``FOOT_MERGE`` are one foot (toes).
FLOOR = 0.08
OFF_PLANE = 0.03
#: ... or, on a narrow body, ``OFF_PLANE_WIDTH`` of its width across the plane.
OFF_PLANE_WIDTH = 0.15
LEG_DROP = 0.08
LEG_STEEP = 0.4
FOOT_MERGE = 0.06
#: The feet that make a floor.
MIN_LEGS = 2
#: Feet apart (:func:`feet_apart`): in the lowest ``GAP_BAND`` of the interior (a fraction of
#: the size), voxels on both sides of the mirror plane and under ``GAP_SHARE`` of them within
#: ``OFF_PLANE`` of it.
GAP_BAND = 0.04
GAP_SHARE = 0.05
#: ... and that band holds at most this share of the interior's widest slice of that height.
GAP_FOOTPRINT = 0.5
#: The soles: the lowest fraction of the height; the shins above them up to ``SHIN_BAND``.
SOLE_BAND = 0.05
SHIN_BAND = 0.2
#: Each cue's typical size, for the confidence.
CUE_SCALE = {"toes": 0.05, "top": 0.1, "ahead": 0.03, "fins": 0.05, "lift": 0.02}
#: How each front cue votes on a body with legs (its sign) and on one without.
LEGGED_FRONT = {"toes": 1.0, "top": 1.0, "ahead": -1.0}
LIMBLESS_FRONT = {"ahead": 1.0}


@dataclass(frozen=True, eq=False)
class Orientation:
    """Up and front of a model.

    Attributes
    ----------
    up : (3,) float64
        Unit vector, up in the input's frame.
    front : (3,) float64
        Unit vector orthogonal to ``up``: where the model faces. Its left is ``cross(up, front)``.
    up_axis, front_axis : str
        The signed axes nearest to ``up`` and ``front`` (``"+Y"``, ``"-Z"``, ...).
    mirror : (3,) float64
        The normal of the mirror plane, the model's left: ``cross(up, front)``.
    mirror_offset : float
        The plane is ``x . mirror == mirror_offset`` (input coordinates).
    symmetry : float
        How mirror-symmetric the interior is about that plane, in [0, 1] (the voxels'
        intersection over union with their image; 1 when up and front were given).
    confidence : float
        In [0, 1]: how clearly the cues picked up and front (1 when both were given).
    legs : int
        Feet found on the floor below ``up`` (:func:`leg_ends`).
    """

    up: np.ndarray
    front: np.ndarray
    up_axis: str
    front_axis: str
    mirror: np.ndarray
    mirror_offset: float
    symmetry: float
    confidence: float
    legs: int = 0


def nearest_axis(vector) -> str:
    """The signed axis (``"+X"`` ... ``"-Z"``) nearest to a vector."""
    v = np.asarray(vector, dtype=np.float64).reshape(3)
    k = int(np.argmax(np.abs(v)))
    return ("+" if v[k] >= 0 else "-") + "XYZ"[k]


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def snap(v) -> np.ndarray:
    """``v`` as a unit vector, replaced by the nearest signed axis within
    :data:`SNAP_DEGREES`."""
    v = _unit(v)
    k = int(np.argmax(np.abs(v)))
    if abs(v[k]) >= np.cos(np.radians(SNAP_DEGREES)):
        out = np.zeros(3)
        out[k] = np.sign(v[k])
        return out
    return v


def limb_chains(parents) -> list:
    """The limbs of a skeleton tree: for each leaf, the joints from the nearest branch joint
    (or, on a skeleton that is one path, the other end) out to the leaf.

    Parameters
    ----------
    parents : (j,) int
        -1 for the root.

    Returns
    -------
    list of (c,) int64 arrays
        Root of the limb first, leaf last; in leaf order.
    """
    parents = np.asarray(parents, dtype=np.int64).reshape(-1)
    n = len(parents)
    neighbours: list[list[int]] = [[] for _ in range(n)]
    for child, parent in enumerate(parents):
        if parent >= 0:
            neighbours[child].append(int(parent))
            neighbours[int(parent)].append(child)
    chains = []
    for leaf in range(n):
        if len(neighbours[leaf]) != 1:
            continue
        path, previous, current = [leaf], -1, leaf
        while True:
            step = [k for k in neighbours[current] if k != previous]
            if not step:
                break
            previous, current = current, step[0]
            path.append(current)
            if len(neighbours[current]) != 2:
                break
        chains.append(np.array(path[::-1], dtype=np.int64))
    return chains


def leg_ends(joints, chains, points, up, mirror, offset, size=None) -> np.ndarray:
    """The feet a model stands on if ``up`` is its up: the ends of limb chains that leave the
    mirror plane, descend along ``up`` and end at the floor (fractions of the model's size:
    :data:`FLOOR`, :data:`OFF_PLANE`, :data:`LEG_DROP`, :data:`LEG_STEEP`), limb ends within
    :data:`FOOT_MERGE` of each other counted once.

    Parameters
    ----------
    joints : (j, 3) float
        Joint positions (unit cube).
    chains : list of int arrays
        :func:`limb_chains`.
    points : (k, 3) float
        Surface points (unit cube): the floor is their lowest along ``up``.
    up, mirror : (3,) float
        Unit vectors.
    offset : float
        The mirror plane ``x . mirror == offset``.
    size : float, optional
        The model's size (:func:`model_size` of ``points`` when not given).

    Returns
    -------
    (f, 3) float64
        One end per foot.
    """
    size = model_size(points) if size is None else size
    return _leg_ends(joints, chains, points, up, mirror, offset, size)[0]


def _leg_ends(joints, chains, points, up, mirror, offset, size):
    """:func:`leg_ends` and the sum of the legs' drops along ``up``."""
    floor = float((points @ up).min())
    across = points @ mirror
    off_plane = min(OFF_PLANE * size, OFF_PLANE_WIDTH * float(across.max() - across.min()))
    ends, drops = [], []
    for chain in chains:
        if len(chain) < 2:
            continue
        end, root = joints[chain[-1]], joints[chain[0]]
        drop = float((root - end) @ up)
        if (end @ up - floor < FLOOR * size and abs(end @ mirror - offset) > off_plane
                and drop > LEG_DROP * size
                and drop >= LEG_STEEP * float(np.linalg.norm(root - end))):
            ends.append(end)
            drops.append(drop)
    feet: list[np.ndarray] = []
    for end in ends:
        if all(np.linalg.norm(end - f) > FOOT_MERGE * size for f in feet):
            feet.append(end)
    return np.array(feet).reshape(-1, 3), float(sum(drops))


def feet_apart(interior, up, mirror, offset, size) -> bool:
    """Whether the interior stands on separate feet either side of the mirror plane when
    ``up`` is up (legs the curve skeleton merged or stopped short of the floor): its lowest
    :data:`GAP_BAND` has voxels on both sides, in like numbers, almost none
    (:data:`GAP_SHARE`) on the plane, and few against the widest slice of the body
    (:data:`GAP_FOOTPRINT`)."""
    h = interior @ up
    low = h < h.min() + GAP_BAND * size
    band = interior[low]
    # Feet are small against the body above them (a ring or a slab lying flat is not).
    slices = np.bincount(((h - h.min()) / (GAP_BAND * size)).astype(np.int64))
    if len(band) < 4 or len(band) > GAP_FOOTPRINT * slices.max():
        return False
    side = band @ mirror - offset
    near = np.abs(side) <= OFF_PLANE * size
    left, right = int((side > 0).sum()), int((side < 0).sum())
    return bool(left and right and near.mean() < GAP_SHARE
                and min(left, right) >= 0.25 * max(left, right))


def model_size(points) -> float:
    """The longest side of the points' bounding box."""
    columns = np.ascontiguousarray(np.asarray(points, dtype=np.float64).T)  # fast row reductions
    return max(float((columns.max(axis=1) - columns.min(axis=1)).max()), 1e-12)


#: The surface and interior points the cues read at most (evenly strided, deterministic).
MAX_POINTS = 6000


def _strided(points, limit: int = MAX_POINTS):
    step = -(-len(points) // limit)
    return np.ascontiguousarray(points[::step] if step > 1 else points, dtype=np.float64)


def mirror_plane_of(grid, interior: np.ndarray) -> tuple[np.ndarray, float, float]:
    """The model's plane of mirror symmetry (unit cube).

    The grid-axis plane of the interior voxels
    (:func:`forcerig.skeleton.symmetry.grid_mirror_plane`,
    measured once per grid and shared with the skeleton's symmetry rule) when it overlaps its
    image by :data:`AXIS_PLANE_IOU`; otherwise the best of it and the interior's principal
    planes through its centroid (a model turned off the grid's axes). A body
    :data:`ELONGATED` times longer than wide that the grid mirrors across its length (a
    capsule, a snake) takes the best grid plane along its length instead.

    Parameters
    ----------
    grid : Grid
    interior : (k, 3) float
        The interior voxel centres.

    Returns
    -------
    normal : (3,) float64
    offset : float
        The plane is ``x . normal == offset``.
    iou : float
        The voxels' overlap with their mirror image.
    """
    known = grid_mirror_plane(grid, min_iou=0.0)
    centroid = interior.mean(axis=0)
    best = (np.eye(3)[0], float(centroid[0]), 0.0)
    if known is not None:
        axis, m, iou = known
        # Voxel i reflects to m - i: the plane passes through the centre of index m / 2.
        offset = float(grid.origin[axis] + (m / 2.0 + 0.5) * grid.voxel_size)
        best = (np.eye(3)[axis], offset, float(iou))
        # A long body mirrored across its length (a capsule, a snake: symmetric both ways)
        # is mirrored across its length's other grid plane instead, so that its length lies
        # in the plane.
        extent = np.ptp(interior, axis=0)
        if axis == int(np.argmax(extent)) and extent[axis] >= ELONGATED * np.sort(extent)[1]:
            across = []
            for other in range(3):
                if other == axis:
                    continue
                normal = np.eye(3)[other]
                # The planes of half-voxel steps about the centroid (voxels map onto voxels
                # across one of them).
                base = grid.origin[other] + grid.voxel_size * (
                    np.round((centroid[other] - grid.origin[other]) / grid.voxel_size * 2) / 2)
                for k in (-1, 0, 1):
                    offset = float(base + k * grid.voxel_size / 2)
                    across.append((_mirror_iou(grid, interior, normal, offset), -other,
                                   normal, offset))
            other_iou, _, normal, offset = max(across, key=lambda t: (t[0], t[1]))
            if other_iou >= 0.5:
                best = (normal, offset, other_iou)
                iou = other_iou
        if iou >= AXIS_PLANE_IOU:
            return best
    centroid = interior.mean(axis=0)
    centred = interior - centroid
    _, axes = np.linalg.eigh(centred.T @ centred)
    for normal in axes.T:
        normal = snap(normal)
        if np.max(np.abs(normal)) == 1.0:
            continue  # a grid axis: measured above with its best offset
        offset = float(centroid @ normal)
        iou = _mirror_iou(grid, interior, normal, offset)
        if iou > best[2]:
            best = (normal, offset, iou)
    return best


def _mirror_iou(grid, interior, normal, offset) -> float:
    """The share of interior voxel centres whose mirror image is an interior voxel too."""
    image = interior - 2.0 * np.outer(interior @ normal - offset, normal)
    index = np.floor((image - grid.origin) / grid.voxel_size).astype(np.int64)
    inside = np.all((index >= 0) & (index < np.asarray(grid.shape)), axis=1)
    hit = np.zeros(len(interior), dtype=bool)
    i = index[inside]
    hit[inside] = grid.interior[i[:, 0], i[:, 1], i[:, 2]]
    share = float(hit.mean()) if len(hit) else 0.0
    return share / (2.0 - share) if share > 0 else 0.0  # |A & B| / |A | B| for |A| == |B|


def front_cues(points, interior, up, front, size=None) -> dict:
    """Cues that ``front`` (not ``-front``) is the facing of a model whose up is ``up``, each
    a fraction of the model's size, positive for ``front``:

    ``toes``
        the soles (the lowest :data:`SOLE_BAND` of the height) reach ahead of the shins
        above them (up to :data:`SHIN_BAND`);
    ``top``
        the top quarter of the surface lies ahead of the whole (a head raised on a neck);
    ``ahead``
        the volume lies ahead of the surface's vertices (a thick head in front, a thin tail,
        tail fin and flat fins behind; negative on a body whose face and hands carry the
        detail, its vertices, in front).
    """
    size = model_size(points) if size is None else size
    h = points @ up
    d = points @ front
    low, high = float(h.min()), float(h.max())
    t = (h - low) / max(high - low, 1e-12)
    sole = t < SOLE_BAND
    shin = (t >= SOLE_BAND) & (t < SHIN_BAND)
    toes = (float(d[sole].mean()) - float(d[shin].mean())) / size \
        if sole.any() and shin.any() else 0.0
    top = float(d[t > 0.75].mean() - d.mean()) / size if (t > 0.75).any() else 0.0
    ahead = (float((interior @ front).mean()) - float(d.mean())) / size
    return {"toes": toes, "top": top, "ahead": ahead}


def up_cues(points, interior, joints, chains, up, mirror, offset, size=None) -> dict:
    """Cues that ``up`` (not ``-up``) is up for a model without legs, each a fraction of the
    model's size, positive for ``up``:

    ``fins``
        the limbs that leave the mirror plane (fins, flippers) end below the body's middle;
    ``lift``
        the volume lies above the surface (thin parts, fins and tails, hang lower than the
        body's bulk).
    """
    size = model_size(points) if size is None else size
    middle = float((interior @ up).mean())
    paired = [joints[c[-1]] @ up - middle for c in chains
              if len(c) >= 2 and abs(joints[c[-1]] @ mirror - offset) > OFF_PLANE * size]
    fins = -float(np.mean(paired)) / size if paired else 0.0
    lift = (middle - float((points @ up).mean())) / size
    return {"fins": fins, "lift": lift}


def orient_arrays(points, interior, joints, parents, grid, *, up=None, front=None
                  ) -> Orientation:
    """:func:`find_orientation` on arrays, all in the unit cube.

    Parameters
    ----------
    points : (k, 3) float
        Surface points (the model's vertices).
    interior : (v, 3) float
        Interior voxel centres of ``grid``.
    joints : (j, 3) float
        The curve skeleton's joints.
    parents : (j,) int
    grid : Grid
        The voxel grid (its interior is mirrored to find the plane).
    up, front : (3,) float, optional
        Given directions (unit vectors); the other is found across it.

    Returns
    -------
    Orientation
        In the unit cube's frame (which only scales and shifts the input's).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    interior = np.asarray(interior, dtype=np.float64).reshape(-1, 3)
    if not len(interior):
        interior = points
    joints = np.asarray(joints, dtype=np.float64).reshape(-1, 3)
    chains = limb_chains(parents)
    points, interior = _strided(points), _strided(interior)
    size = model_size(points)
    if up is not None and front is not None:
        up, front = _unit(up), _unit(front)
        if abs(up @ front) > 1e-6:
            problem = f"must differ from up and be orthogonal to it, got {nearest_axis(front)}"
            raise OptionError(f"front {problem}", option="front", problem=problem)
        mirror = np.cross(up, front)
        offset = float(interior.mean(axis=0) @ mirror)
        legs = len(leg_ends(joints, chains, points, up, mirror, offset, size))
        return _result(up, front, offset, 1.0, 1.0, legs)
    if up is not None or front is not None:
        given = _unit(up if up is not None else front)
        # The plane holds the given axis: its normal is the grid axis (or the interior's
        # principal axis) across it that mirrors the interior best.
        centred = interior - interior.mean(axis=0)
        across = [a - (a @ given) * given for a in list(np.eye(3)) + list(
            np.linalg.eigh(centred.T @ centred)[1].T)]
        across = [snap(a) for a in across if np.linalg.norm(a) > 0.5]
        scored = [(_mirror_iou(grid, interior, a, float(interior.mean(axis=0) @ a)), k)
                  for k, a in enumerate(across)]
        iou, k = max(scored)
        mirror = across[k]
        offset = float(interior.mean(axis=0) @ mirror)
        other = _unit(np.cross(mirror, given))
        if up is not None:
            ups = [given]
        else:
            ups = [other, -other]
    else:
        mirror, offset, iou = mirror_plane_of(grid, interior)
        # The plane's two axes: grid axes when it is a grid plane, else the interior's
        # principal axes within it.
        if np.max(np.abs(mirror)) == 1.0:
            k = int(np.argmax(np.abs(mirror)))
            a1 = np.eye(3)[(k + 1) % 3]
        else:
            centred = interior - interior.mean(axis=0)
            in_plane = centred - np.outer(centred @ mirror, mirror)
            _, axes = np.linalg.eigh(in_plane.T @ in_plane)
            a1 = snap(axes[:, 2] - (axes[:, 2] @ mirror) * mirror)
        a2 = _unit(np.cross(mirror, a1))
        ups = [a1, -a1, a2, -a2]
    # Up: where the legs stand.
    found = [_leg_ends(joints, chains, points, u, mirror, offset, size) for u in ups]
    feet = [f for f, _ in found]
    drops = [d for _, d in found]
    standing = [len(f) for f in feet]
    if max(standing) < MIN_LEGS:
        # No legs in the skeleton: feet apart on the floor still stand.
        standing = [MIN_LEGS if feet_apart(interior, u, mirror, offset, size) else n
                    for u, n in zip(ups, standing)]
    ranked = sorted(range(len(ups)), key=lambda k: (-standing[k], -drops[k], k))
    best = ranked[0]
    legged = standing[best] >= MIN_LEGS
    if legged:
        second = standing[ranked[1]] if len(ranked) > 1 else 0
        up_margin = 1.0 + standing[best] - second if len(ranked) > 1 else 3.0
        chosen_up = ups[best]
    elif len(ups) == 1:
        chosen_up, up_margin = ups[0], 3.0
    else:
        if len(ups) == 4:
            # No legs: a body lies along its length, so up is the plane's shorter axis.
            e1, e2 = (float(np.ptp(interior @ a)) for a in (a1, a2))
            axis = a2 if e2 < e1 else a1
        else:
            axis = ups[0]
        cues = up_cues(points, interior, joints, chains, axis, mirror, offset, size)
        vote = sum(cues[k] / CUE_SCALE[k] for k in cues)
        chosen_up = axis if vote >= 0 else -axis
        up_margin = abs(vote)
    # Front: across the plane, signed by the toes, else by the volume ahead.
    if front is not None:
        chosen_front, front_margin = _unit(front), 3.0
    else:
        f = _unit(np.cross(mirror, chosen_up))
        cues = front_cues(points, interior, chosen_up, f, size)
        votes = LEGGED_FRONT if legged else LIMBLESS_FRONT
        value = sum(w * cues[k] / CUE_SCALE[k] for k, w in votes.items())
        chosen_front = f if value >= 0 else -f
        front_margin = abs(value)
    confidence = float(np.tanh(up_margin) * np.tanh(front_margin))
    return _result(chosen_up, chosen_front, offset if np.cross(chosen_up, chosen_front) @ mirror
                   > 0 else -offset, float(iou), confidence, standing[best] if legged else 0)


def _result(up, front, offset, symmetry, confidence, legs) -> Orientation:
    up = _unit(up)
    front = _unit(front - (front @ up) * up)
    mirror = np.cross(up, front)
    for v in (up, front, mirror):
        v[np.abs(v) < 1e-12] = 0.0
        v += 0.0  # no negative zeros
        v.setflags(write=False)
    return Orientation(up=up, front=front, up_axis=nearest_axis(up),
                       front_axis=nearest_axis(front), mirror=mirror,
                       mirror_offset=float(offset), symmetry=float(np.clip(symmetry, 0.0, 1.0)),
                       confidence=float(np.clip(confidence, 0.0, 1.0)), legs=int(legs))


def find_orientation(model, field, skeleton, *, up=None, front=None) -> Orientation:
    """Find a model's up and facing from its shape and curve skeleton.

    Parameters
    ----------
    model : Model
    field : ForceField
        Its force field: the grid's interior voxels are the volume mirrored.
    skeleton : Skeleton
        Its curve skeleton (stages 7-13), in the input's coordinates.
    up, front : str, (3,) float or None
        ``auto``/None, a signed axis (``+X`` ... ``-Z``) or a vector: given, it is kept and the
        other is found across it.

    Returns
    -------
    Orientation
        In the input's frame (the unit cube only scales and shifts it; the plane's offset is
        in input units). Deterministic: no sampling.
    """
    up_v, front_v = parse_axis(up, "up"), parse_axis(front, "front")
    joints = model.to_unit(skeleton.positions)
    found = orient_arrays(model.vertices, field.grid.centers, joints, skeleton.parents,
                          field.grid, up=up_v, front=front_v)
    # x_unit = (x - offset) * scale, so the plane x_unit . n = c is x . n = c / scale + offset . n
    offset = found.mirror_offset / model.scale + float(np.asarray(model.offset) @ found.mirror)
    return Orientation(up=found.up, front=found.front, up_axis=found.up_axis,
                       front_axis=found.front_axis, mirror=found.mirror, mirror_offset=offset,
                       symmetry=found.symmetry, confidence=found.confidence, legs=found.legs)
