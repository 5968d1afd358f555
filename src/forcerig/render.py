"""Pictures of a mesh with skeletons drawn over it, from the front, the side and the top.

The mesh is rasterised here (a numba kernel, cached on disk like the pipeline's) with a depth
buffer under an orthographic camera, flat-shaded and supersampled; matplotlib (the Agg backend,
imported inside the functions so that ``import forcerig`` stays fast) then shows that image and
draws every skeleton's bones and joints on top of it, so joints inside the body stay visible.
The same inputs always give the same picture.
"""

from __future__ import annotations

import numba
import numpy as np

#: Camera of each view for a Y-up model (glTF's convention): the image's right and up
#: directions; the camera looks along ``-(right x up)``. ``front`` looks at the model's +Z side,
#: ``side`` at its +X side, ``top`` down from +Y with the front at the bottom.
VIEWS = {
    "front": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "back": ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "side": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    "top": ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0)),
}

#: Rotation taking a model's up axis to +Y.
_UP = {
    "y": np.eye(3),
    "z": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    "x": np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
}

#: Pixels of one view, square.
DEFAULT_VIEW_SIZE = 480

#: The mesh is rasterised at this many samples per pixel along each axis, then filtered down.
SUPERSAMPLE = 2


def _camera(view: str, up: str) -> np.ndarray:
    """``(3, 3)`` rows: image right, image up, towards the viewer, in model coordinates."""
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; use one of {', '.join(VIEWS)}")
    if up not in _UP:
        raise ValueError(f"unknown up axis {up!r}; use x, y or z")
    right, upward = (np.array(v) for v in VIEWS[view])
    frame = np.stack([right, upward, np.cross(right, upward)])
    return frame @ _UP[up]


def project(points: np.ndarray, view: str = "front", up: str = "y") -> np.ndarray:
    """Orthographic projection of ``(k, 3)`` points into a view.

    Parameters
    ----------
    points : (k, 3) float
    view : {"front", "back", "side", "top"}
    up : {"y", "z", "x"}
        The model's up axis.

    Returns
    -------
    (k, 3) float64
        Image x, image y, and depth (larger is nearer the camera).
    """
    return np.asarray(points, dtype=np.float64).reshape(-1, 3) @ _camera(view, up).T


def rasterize(xy: np.ndarray, depth: np.ndarray, values: np.ndarray, width: int,
              height: int) -> tuple[np.ndarray, np.ndarray]:
    """Rasterise triangles into a depth-buffered image: the nearest triangle at each pixel.

    Parameters
    ----------
    xy : (m, 3, 2) float
        Corners in pixel coordinates: x to the right from 0 to ``width``, y *down* from 0 to
        ``height``; pixel ``(r, c)`` is sampled at its centre ``(c + 0.5, r + 0.5)``.
    depth : (m, 3) float
        Depth of each corner, larger nearer; interpolated across the triangle.
    values : (m,) float
        A value per triangle (its shade).
    width, height : int

    Returns
    -------
    image : (height, width) float64
        The value of the nearest triangle covering each pixel, NaN where none does.
    face : (height, width) int64
        Its index, -1 where none; of two triangles at the same depth, the lower index.
    """
    xy = np.ascontiguousarray(xy, dtype=np.float64).reshape(-1, 3, 2)
    depth = np.ascontiguousarray(depth, dtype=np.float64).reshape(-1, 3)
    face = _rasterize(xy, depth, int(width), int(height))
    values = np.asarray(values, dtype=np.float64)
    image = np.where(face >= 0, values[np.maximum(face, 0)] if len(values) else 0.0, np.nan)
    return image, face


@numba.njit(cache=True)
def _rasterize(xy, depth, width, height):
    zbuf = np.full((height, width), -np.inf)
    face = np.full((height, width), -1, dtype=np.int64)
    for t in range(xy.shape[0]):
        ax, ay = xy[t, 0, 0], xy[t, 0, 1]
        bx, by = xy[t, 1, 0], xy[t, 1, 1]
        cx, cy = xy[t, 2, 0], xy[t, 2, 1]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if not (area != 0.0 and np.isfinite(area)):
            continue
        inv = 1.0 / area
        x0 = max(0, int(np.floor(min(ax, bx, cx) - 0.5)))
        x1 = min(width - 1, int(np.ceil(max(ax, bx, cx) - 0.5)))
        y0 = max(0, int(np.floor(min(ay, by, cy) - 0.5)))
        y1 = min(height - 1, int(np.ceil(max(ay, by, cy) - 0.5)))
        za, zb, zc = depth[t, 0], depth[t, 1], depth[t, 2]
        for r in range(y0, y1 + 1):
            sy = r + 0.5
            for c in range(x0, x1 + 1):
                sx = c + 0.5
                l0 = ((bx - sx) * (cy - sy) - (by - sy) * (cx - sx)) * inv
                if l0 < -1e-9:
                    continue
                l1 = ((cx - sx) * (ay - sy) - (cy - sy) * (ax - sx)) * inv
                if l1 < -1e-9:
                    continue
                l2 = 1.0 - l0 - l1
                if l2 < -1e-9:
                    continue
                z = l0 * za + l1 * zb + l2 * zc
                if z > zbuf[r, c]:
                    zbuf[r, c] = z
                    face[r, c] = t
    return face


def _skeleton_arrays(skeleton):
    positions = np.asarray(skeleton.positions, dtype=np.float64).reshape(-1, 3)
    bones = np.asarray(skeleton.bones, dtype=np.int64).reshape(-1, 2)
    return positions, bones


def render_rig(path, vertices: np.ndarray, faces: np.ndarray, skeletons=(), *,
               views=("front", "side", "top"), up: str = "y", title: str | None = None,
               view_size: int = DEFAULT_VIEW_SIZE, dpi: int = 100,
               supersample: int = SUPERSAMPLE) -> str:
    """Draw a mesh with skeletons over it, one panel per view, into a PNG.

    Parameters
    ----------
    path : str, os.PathLike or file object
        The PNG to write (atomically), or a binary file object to write it into.
    vertices : (n, 3) float
    faces : (m, 3) int
    skeletons : sequence of (skeleton, colour, label)
        Each skeleton needs ``positions (j, 3)`` and ``bones (e, 2)`` in the mesh's coordinates
        (:class:`forcerig.skeleton.Skeleton`); ``colour`` is any matplotlib colour; ``label``
        goes in the legend (``None`` for none).
    views : sequence of {"front", "back", "side", "top"}
    up : {"y", "z", "x"}
        The model's up axis (glTF models are Y-up).
    title : str, optional
        Drawn above the panels.
    view_size : int
        Pixels per panel; the image is ``view_size * len(views)`` wide and ``view_size`` high.
    dpi : int
    supersample : int
        Mesh samples per pixel along each axis (2: four per pixel, for smooth edges).

    Returns
    -------
    str
        ``path``.
    """
    import os

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    views = tuple(views)
    if not views:
        raise ValueError("give at least one view")
    skeletons = [(s, c, l) for s, c, l in skeletons]

    width, height = view_size * len(views), view_size
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, facecolor="white")
    FigureCanvasAgg(fig)
    top_margin = 0.09 if title else 0.02
    bottom_margin = 0.07 if any(l for _, _, l in skeletons) else 0.02
    panel = 1.0 / len(views)

    triangles = vertices[faces]                                      # (m, 3, 3)
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    lengths = np.linalg.norm(normals, axis=1)
    normals = normals / np.where(lengths > 0, lengths, 1.0)[:, None]
    extent = vertices.max(axis=0) - vertices.min(axis=0) if len(vertices) else np.ones(3)
    marker = 26.0 * (view_size / 480.0) ** 2

    box_width = 0.98 * panel * width
    box_height = (1.0 - top_margin - bottom_margin) * height
    supersample = max(1, int(supersample))
    pixels = max(8, int(round(min(box_width, box_height)))) * supersample

    for k, view in enumerate(views):
        ax = fig.add_axes((k * panel + 0.01 * panel, bottom_margin,
                           0.98 * panel, 1.0 - top_margin - bottom_margin))
        ax.set_axis_off()
        camera = _camera(view, up)

        projected = vertices @ camera.T if len(vertices) else np.zeros((1, 3))
        lo = projected[:, :2].min(axis=0)
        hi = projected[:, :2].max(axis=0)
        for skeleton, _, _ in skeletons:
            p = project(_skeleton_arrays(skeleton)[0], view, up)
            if len(p):
                lo = np.minimum(lo, p[:, :2].min(axis=0))
                hi = np.maximum(hi, p[:, :2].max(axis=0))
        centre = (lo + hi) / 2.0
        half = max(float((hi - lo).max()) / 2.0, 1e-12 * float(extent.max() or 1.0)) * 1.06
        xmin, xmax = centre[0] - half, centre[0] + half
        ymin, ymax = centre[1] - half, centre[1] + half

        if len(faces):
            xyz = triangles @ camera.T                               # (m, 3, 3)
            corners = np.stack([(xyz[:, :, 0] - xmin) / (2 * half) * pixels,
                                (ymax - xyz[:, :, 1]) / (2 * half) * pixels], axis=2)
            facing = np.abs(normals @ camera[2])
            # Light grey, brighter where the triangle faces the camera, with a little light
            # from the upper left to keep overlapping parts apart.
            key = np.clip(normals @ (camera.T @ np.array([-0.4, 0.5, 0.77])), 0.0, 1.0)
            shade = np.clip(0.50 + 0.30 * facing + 0.15 * key, 0.0, 1.0)
            image, _ = rasterize(corners, xyz[:, :, 2], shade, pixels, pixels)
            covered = np.isfinite(image).astype(np.float32)
            value = np.where(covered > 0, image, 0.0).astype(np.float32)
            # Box-filter the samples down to pixels (alpha-weighted shade), then hand
            # matplotlib 8-bit RGBA at about its final size.
            f = supersample
            alpha = sum(covered[i::f, j::f] for i in range(f) for j in range(f)) / (f * f)
            total = sum(value[i::f, j::f] for i in range(f) for j in range(f)) / (f * f)
            grey = np.divide(total, alpha, out=np.ones_like(total), where=alpha > 0)
            rgba = np.empty(grey.shape + (4,), dtype=np.uint8)
            for channel, tint in enumerate((0.97, 0.98, 1.0)):
                rgba[:, :, channel] = np.round(np.clip(grey * tint, 0, 1) * 255)
            rgba[:, :, 3] = np.round(alpha * 255)
            ax.imshow(rgba, extent=(xmin, xmax, ymin, ymax), origin="upper",
                      interpolation="nearest", zorder=1)

        for index, (skeleton, colour, label) in enumerate(skeletons):
            positions, bones = _skeleton_arrays(skeleton)
            p = project(positions, view, up)
            # Earlier skeletons are drawn wider and below later ones, so that where two
            # coincide both still show.
            widen = 1.0 + 0.6 * (len(skeletons) - 1 - index)
            if len(bones):
                segments = np.stack([p[bones[:, 0], :2], p[bones[:, 1], :2]], axis=1)
                ax.add_collection(LineCollection(segments, colors=colour,
                                                 linewidths=1.8 * widen, zorder=3 + 2 * index))
            ax.scatter(p[:, 0], p[:, 1], s=marker * widen ** 2, c=[colour], edgecolors="white",
                       linewidths=0.6, zorder=4 + 2 * index)

        ax.set_xlim(xmin, xmax)
        ax.set_ylim(ymin, ymax)
        ax.set_aspect("equal", adjustable="box")
        ax.text(0.02, 0.98, view, transform=ax.transAxes, va="top", ha="left", fontsize=9,
                color="0.35")

    if title:
        fig.suptitle(title, fontsize=11, y=0.995, va="top")
    labelled = [(c, l) for _, c, l in skeletons if l]
    if labelled:
        from matplotlib.lines import Line2D

        handles = [Line2D([], [], color=c, marker="o", markeredgecolor="white", linewidth=2.0)
                   for c, _ in labelled]
        fig.legend(handles, [l for _, l in labelled], loc="lower center", ncol=len(labelled),
                   frameon=False, fontsize=9)
    if hasattr(path, "write"):  # a file object, e.g. io.BytesIO
        fig.savefig(path, format="png", dpi=dpi, facecolor="white", metadata={"Software": None})
        return path
    import io

    from .export._atomic import atomic_write

    # Drawn in memory, then written atomically: a failed write leaves no partial PNG.
    path = os.fspath(path)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, facecolor="white", metadata={"Software": None})
    atomic_write(path, [buffer.getvalue()])
    return path
