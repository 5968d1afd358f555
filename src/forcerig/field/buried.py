"""Rays through buried faces: where the closed parts of a model overlap, a face of one part can
lie inside another, and a ray's first hit on it is not where the ray leaves the solid (paper
§3.1 sums the force over the skin hits only).

:func:`maybe_buried_faces` marks the faces whose hits must be checked (stage 4, with the ray
scene); :func:`follow_buried` walks the held rays on, crossing by crossing, by winding numbers
over a :class:`Solid` of every face until they leave the solid (stage 5, for
:mod:`forcerig.field.force`'s casts). A single closed part has no such face and costs nothing here.

References
----------
.. [1] Liu et al. 2003, §3.1 (the force's rays), §3 (models of several parts).
"""

from __future__ import annotations

import numpy as np

from .rays import build_scene
from ..geometry.topology import closed_parts
from ..voxels.winding import winding_numbers


#: How far past a crossing a held ray's winding number is evaluated and the ray cast again
#: from, in unit-cube lengths: some 200 float32 steps of a unit-cube coordinate, so the new
#: ray cannot hit the face it starts on, and far thinner than any part a voxel grid resolves.
#: Distances are not shortened by it (each step is added back); two surfaces closer than this
#: along a ray are crossed as one (see :func:`follow_buried`).
BURIED_STEP = 1e-5

#: Most crossings a held ray is walked over before its last crossing is taken as its hit.
BURIED_MAX_ROUNDS = 64

#: Held rays gathered before they are walked together: each round of a walk costs one
#: winding number evaluation over the open parts, whose set-up (a tree over those faces)
#: dominates small ones. About 80 bytes a held ray while walking: some 170 MB at most.
BURIED_RAYS_PER_PASS = 1 << 21


class Solid:
    """The whole model, for following rays through buried faces (paper §3.1).

    Off the surface, the winding number of the model is the sum of that of its closed,
    consistently oriented parts (an integer, constant between crossings, changing by
    ``-sign(s . n)`` where a ray crosses one of their faces) and that of its open parts
    (evaluated where needed). Rays are walked over a scene of every face.
    """

    def __init__(self, vertices, faces, part, backend):
        vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        faces = np.ascontiguousarray(faces, dtype=np.int64)
        self.vertices, self.faces = vertices, faces
        self.scene = build_scene(vertices, faces, backend=backend)
        a, b, c = (vertices[faces[:, j]] for j in range(3))
        self.normals = np.cross(b - a, c - a)
        self.closed = closed_parts(faces, part, len(vertices))[part]
        self.closed_faces = faces[self.closed]
        self.open_faces = faces[~self.closed]
        if len(self.open_faces):
            corners = vertices[self.open_faces].reshape(-1, 3)
            self.open_lo, self.open_hi = corners.min(axis=0), corners.max(axis=0)

    def closed_winding(self, points):
        """Integer winding number of the closed parts at points off them, ``(q,) float64``."""
        if not len(self.closed_faces):
            return np.zeros(len(points))
        return np.rint(winding_numbers(self.vertices, self.closed_faces, points))

    def open_winding(self, points):
        """Winding number of the open parts, ``(q,) float64``.

        Outside the box of all open parts it is below 1/2 in magnitude (the parts lie in an
        open half-space seen from there, less than a hemisphere, unless a sheet folds over
        itself as seen from the point), so adding it cannot turn an integer count over 1/2
        or under it: it is left at 0 there, not evaluated.
        """
        w = np.zeros(len(points))
        if len(self.open_faces):
            near = np.flatnonzero(((points >= self.open_lo) & (points <= self.open_hi))
                                  .all(axis=1))
            if len(near):
                w[near] = winding_numbers(self.vertices, self.open_faces, points[near])
        return w


def buried_check(scene, maybe_buried, solid):
    """``(maybe, solid)``: per face of the scene plus one False slot for a miss's face -1,
    whether a hit must be followed on, and the :class:`Solid` to follow it through; ``(None,
    solid)`` when no face may be buried."""
    if maybe_buried is None or not np.any(maybe_buried):
        return None, solid
    if solid is None:
        raise ValueError("maybe_buried needs solid=(vertices, faces)")
    maybe = np.append(np.asarray(maybe_buried, dtype=np.bool_), False)
    if not isinstance(solid, Solid):
        vertices, faces = solid[0], solid[1]
        part = solid[2] if len(solid) > 2 else np.zeros(len(faces), dtype=np.int64)
        solid = Solid(vertices, faces, part, scene.backend)
    return maybe, solid


def follow_buried(solid, points, point, direction):
    """Distance along each held ray to where it leaves the solid (paper §3.1).

    Each ray is walked from its point over every face of the model, crossing by crossing:
    the winding number just past each crossing is the closed parts' count (their winding
    number at the point, then ``-sign(s . n)`` per crossing of one of their faces) plus the
    open parts' winding number there; the ray leaves the solid at the first crossing after
    which it is 1/2 or less. All live rays advance one crossing per round.

    Two faces closer together along a ray than :data:`BURIED_STEP` (parts whose surfaces
    touch) are crossed as one, which can leave the count wrong; two checks catch it. Out of
    the solid, the next closed face a ray crosses must take it in, so a ray whose count says
    it has left but whose next crossing leaves a closed part is asked the winding number
    there, and walked on if still inside. Past its last crossing a ray has closed-part
    winding number exactly 0, so a ray that escapes with a count other than 0 was
    miscounted: those few are walked again with the whole model's winding number evaluated
    past every crossing (:func:`_walk_exactly`). A count too high and then too low again
    (two such misses on one ray) is not caught.

    Parameters
    ----------
    solid : Solid
    points : (k, 3) float32
    point : (h,) int64
        The point each held ray starts from.
    direction : (h, 3) float64
        Its unit direction.

    Returns
    -------
    (h,) float64
        Distance to where the ray leaves the solid; ``inf`` if it escapes.
    """
    starts, index = np.unique(point, return_inverse=True)
    origin = points[starts].astype(np.float64)
    count = solid.closed_winding(origin)[index]
    origin = origin[index]
    t = np.full(len(point), np.inf)
    along = np.zeros(len(point))  # where each ray's next cast starts
    live = np.arange(len(point))
    miscounted = []
    for _ in range(BURIED_MAX_ROUNDS):
        if not len(live):
            break
        d = direction[live]
        o = origin[live] + along[live, None] * d
        t_hit, face = solid.scene.first_hit(o, d)
        hit = face >= 0
        escaped = live[~hit]
        miscounted.append(escaped[count[escaped] != 0])
        live, d, o, t_hit, face = live[hit], d[hit], o[hit], t_hit[hit], face[hit]
        crossing = np.sign(np.einsum("ij,ij->i", d, solid.normals[face]))
        count[live] -= np.where(solid.closed[face], crossing, 0.0)
        beyond = o + (t_hit + BURIED_STEP)[:, None] * d
        w_open = solid.open_winding(beyond)
        out = count[live] + w_open <= 0.5
        suspect = np.flatnonzero(out)[_leaves_next(solid, beyond[out], d[out])]
        if len(suspect):
            # Out of the solid, the next closed face a ray crosses must take it in: one it
            # leaves through means a crossing was missed here. Ask the winding number.
            w = winding_numbers(solid.vertices, solid.faces, beyond[suspect])
            inside = w > 0.5
            count[live[suspect[inside]]] = np.rint(w[inside] - w_open[suspect[inside]])
            out[suspect[inside]] = False
        t[live[out]] = along[live[out]] + t_hit[out]
        live, t_hit = live[~out], t_hit[~out]
        along[live] += t_hit + BURIED_STEP
    # Rays still inside after the last round take their last crossing.
    t[live] = along[live] - BURIED_STEP
    miscounted = np.concatenate(miscounted)
    if len(miscounted):
        t[miscounted] = _walk_exactly(solid, origin[miscounted], direction[miscounted])
    return t


def _leaves_next(solid, origin, direction):
    """``(r,) bool``: the next face each ray hits is a closed part's, crossed outwards."""
    _, face = solid.scene.first_hit(origin, direction)
    hit = np.flatnonzero(face >= 0)
    leaves = np.zeros(len(origin), dtype=np.bool_)
    g = face[hit]
    leaves[hit] = solid.closed[g] & (np.einsum("ij,ij->i", direction[hit],
                                               solid.normals[g]) > 0)
    return leaves


def _walk_exactly(solid, origin, direction):
    """Distance along rays to where they leave the solid, by the winding number past every
    crossing (exact, slower: one near-surface winding evaluation a crossing).

    Parameters
    ----------
    solid : Solid
    origin, direction : (r, 3) float64

    Returns
    -------
    (r,) float64
        ``inf`` for rays that escape.
    """
    t = np.full(len(origin), np.inf)
    along = np.zeros(len(origin))
    live = np.arange(len(origin))
    for _ in range(BURIED_MAX_ROUNDS):
        if not len(live):
            break
        d = direction[live]
        o = origin[live] + along[live, None] * d
        t_hit, face = solid.scene.first_hit(o, d)
        hit = face >= 0
        live, d, o, t_hit = live[hit], d[hit], o[hit], t_hit[hit]
        beyond = o + (t_hit + BURIED_STEP)[:, None] * d
        out = winding_numbers(solid.vertices, solid.faces, beyond) <= 0.5
        t[live[out]] = along[live[out]] + t_hit[out]
        live, t_hit = live[~out], t_hit[~out]
        along[live] += t_hit + BURIED_STEP
    t[live] = along[live] - BURIED_STEP
    return t


def maybe_buried_faces(model, grid):
    """Faces of the model whose hits must be followed on: they may be buried (paper §3.1).

    A face can be buried only inside another part, so only where its box meets another
    part's box; or, in a part passing through itself (one with buried faces of its own),
    anywhere. A single closed part
    with no buried face gives None at no cost. The test is on boxes, not sample points, so
    it misses no face that straddles a seam however the seam cuts it; following the extra
    rays on (cheap: a few casts each) is what it costs.

    Returns
    -------
    (m,) bool or None
        None when no face may be buried. Faces out of the scene (``~grid.skin_faces``) are
        False.
    """
    kept = np.asarray(grid.skin_faces, dtype=np.bool_)
    if model.n_parts <= 1:
        return None if kept.all() else kept.copy()
    vertices, faces, part = model.vertices, model.faces, model.part
    tri = vertices[faces]
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    part_lo = np.full((model.n_parts, 3), np.inf)
    part_hi = np.full((model.n_parts, 3), -np.inf)
    np.minimum.at(part_lo, part, lo)
    np.maximum.at(part_hi, part, hi)
    # A part with buried faces of its own may pass through itself: all of it may be buried.
    self_buried = np.zeros(model.n_parts, dtype=np.bool_)
    self_buried[part[~kept]] = True
    maybe = self_buried[part]
    for p in range(model.n_parts):
        maybe |= (part != p) & (lo <= part_hi[p]).all(axis=1) & (hi >= part_lo[p]).all(axis=1)
    maybe &= kept
    return maybe if maybe.any() else None
