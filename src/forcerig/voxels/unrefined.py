"""Stage 6, what is left: the parts that the multi-resolution voxelisation
(:mod:`forcerig.voxels.refine`, the paper's future work, §5) leaves without a curve of their own, and
the warning that names them by size and position, so a user can act on it."""

from __future__ import annotations

import warnings

import numpy as np

from .refine import (MIN_PART_SIZE, MIN_REGION_VOXELS, UNCOVERED_VOXELS, covering_interior,
                     distance_to_cover, part_sizes, uncovered_vertices)
from .voxelize import Grid, ThinPartWarning

__all__ = ["parts_without_curve", "warn_unrefined"]


def parts_without_curve(model, grid: Grid, refined) -> list:
    """Parts left without a curve: they hold no interior voxel of their own at the base size,
    their skin runs past the body's interior (some point farther than
    :data:`UNCOVERED_VOXELS` + :data:`MIN_REGION_VOXELS` base voxels from every covering
    voxel centre, as :func:`find_thin_regions` asks of a region), and no fine component
    covers them (none of their points within :data:`UNCOVERED_VOXELS` fine voxels of one).

    A part lying on or in the body (an eye in its socket, a shoe over a foot, a garment) is not
    listed: the body's curve runs within a voxel or two of all of it.

    Returns
    -------
    list of int
    """
    missing = []
    h = grid.voxel_size
    coverage = covering_interior(grid) if grid.empty_parts else None
    for p in grid.empty_parts:
        points = model.vertices[np.unique(model.faces[model.part == p])]
        farthest = distance_to_cover(points, grid, coverage).max()
        if farthest < (UNCOVERED_VOXELS + MIN_REGION_VOXELS) * h:
            continue  # on the body
        lo, hi = points.min(axis=0), points.max(axis=0)
        reached = False
        for piece in refined:
            g = piece.field.grid
            g_hi = g.origin + np.asarray(g.shape) * g.voxel_size
            if (g.origin > hi + g.voxel_size * UNCOVERED_VOXELS).any() or \
                    (g_hi < lo - g.voxel_size * UNCOVERED_VOXELS).any():
                continue
            if not uncovered_vertices(points, g.origin, g.voxel_size, g.interior).all():
                reached = True
                break
        if not reached:
            missing.append(int(p))
    return missing


def _describe(model, p: int, size: float) -> str:
    points = model.to_input(model.vertices[np.unique(model.faces[model.part == p])])
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    extent = float((points.max(axis=0) - points.min(axis=0)).max())
    # Rounding noise of the unit-cube round trip (1e-16 for 0) would read as a position.
    span = float(np.ptp(model.to_input(model.vertices), axis=0).max())
    centre = np.where(np.abs(centre) < 1e-9 * span, 0.0, centre)
    return (f"{extent:.3g} across ({100 * size:.1f}% of the model) at "
            f"({centre[0]:.3g}, {centre[1]:.3g}, {centre[2]:.3g})")


def warn_unrefined(model, grid: Grid, refined, voxel_size: float) -> None:
    """Warn of the parts left without a curve of their own, by size and position.

    Parts smaller than :data:`MIN_PART_SIZE` of the model (buttons, eyes, buckles: what
    artists leave without joints) are not refined; the others were refined as far as the
    cap allowed. Either way they move with the nearest joint.
    """
    missing = parts_without_curve(model, grid, refined)
    if not missing:
        return
    size = part_sizes(model)
    small = [p for p in missing if size[p] < MIN_PART_SIZE]
    large = sorted((p for p in missing if size[p] >= MIN_PART_SIZE), key=lambda p: -size[p])
    messages = []
    if large:
        shown = "; ".join(_describe(model, p, size[p]) for p in large[:3])
        more = f" and {len(large) - 3} more" if len(large) > 3 else ""
        one = len(large) == 1
        messages.append(
            f"{len(large)} part{'' if one else 's'} thinner than voxel size {voxel_size:.4g} "
            f"{'gets' if one else 'get'} no joints of {'its' if one else 'their'} own, even "
            f"refined locally, and {'moves' if one else 'move'} with the nearest joint: "
            f"{shown}{more}. A smaller --voxel-size gives {'it' if one else 'them'} joints")
    if small:
        largest = max(small, key=lambda p: size[p])
        one = len(small) == 1
        messages.append(
            f"{len(small)} small part{'' if one else 's'} (under {100 * MIN_PART_SIZE:.0f}% "
            f"of the model's size, as buttons, eyes or buckles, which artists leave without "
            f"joints; the largest {_describe(model, largest, size[largest])}) "
            f"{'moves' if one else 'move'} with the nearest joint")
    warnings.warn(f"{model.source}: " + "; ".join(messages) + ".", ThinPartWarning,
                  stacklevel=3)
