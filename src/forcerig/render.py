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

#: Each view's image right and image up, in a frame where the model's up is +Y and its front
#: faces +Z; the camera looks along ``-(right x up)``. ``front`` looks at the model's face,
#: ``side`` at its left side (the +X side of a model facing +Z), ``top`` down with the front at
#: the bottom.
VIEWS = {
    "front": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "back": ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "side": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    "top": ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0)),
}

#: Rotation taking a model's up axis to +Y (and its conventional front, see
#: :data:`CONVENTIONAL_FRONT`, to +Z).
_UP = {
    "y": np.eye(3),
    "z": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    "x": np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
}

#: The front a file's convention gives, by up axis: glTF (Y-up) models face +Z; Z-up models
#: (Blender) face -Y.
CONVENTIONAL_FRONT = {"y": (0.0, 0.0, 1.0), "z": (0.0, -1.0, 0.0), "x": (0.0, 0.0, 1.0)}

#: Surface samples of the search for the mirror plane in :func:`facing`: the first
#: ``_FACING_COARSE_SAMPLES`` of them every ``_FACING_COARSE_STEP`` degrees, then all of them
#: to the degree around the best.
_FACING_SAMPLES = 3000
_FACING_COARSE_SAMPLES = 1000
_FACING_COARSE_STEP = 6.0

#: Pixels of one view, square.
DEFAULT_VIEW_SIZE = 480

#: The mesh is rasterised at this many samples per pixel along each axis, then filtered down.
SUPERSAMPLE = 2

#: Colour ramp of skin-weight pictures, weight 0 to 1 (matplotlib's "coolwarm" at five stops):
#: blue where the joint has no pull, red where it has all of it. The viewer page uses the same.
WEIGHT_COLOURS = (
    (0.230, 0.299, 0.754),
    (0.552, 0.690, 0.996),
    (0.866, 0.865, 0.865),
    (0.956, 0.604, 0.486),
    (0.706, 0.016, 0.150),
)


def weight_colours(weights) -> np.ndarray:
    """RGB colours of skin weights on the :data:`WEIGHT_COLOURS` ramp.

    Parameters
    ----------
    weights : (n,) float
        Weights in ``[0, 1]`` (clipped).

    Returns
    -------
    (n, 3) float64
        Weight 0 gets the first colour, weight 1 the last, linear in between.
    """
    ramp = np.asarray(WEIGHT_COLOURS, dtype=np.float64)
    w = np.clip(np.asarray(weights, dtype=np.float64).ravel(), 0.0, 1.0)
    stops = np.linspace(0.0, 1.0, len(ramp))
    return np.stack([np.interp(w, stops, ramp[:, c]) for c in range(3)], axis=1)


def _surface_samples(vertices, faces, count, rng):
    corners = vertices[faces]
    area = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]),
                          axis=1)
    if not np.isfinite(area).all() or area.sum() <= 0:
        return vertices
    pick = rng.choice(len(faces), size=count, p=area / area.sum())
    r = rng.random((count, 2))
    s = np.sqrt(r[:, 0])
    weights = np.stack([1.0 - s, s * (1.0 - r[:, 1]), s * r[:, 1]], axis=1)
    return np.einsum("nk,nkd->nd", weights, corners[pick])


def facing(vertices, faces, up: str = "y") -> np.ndarray:
    """The direction a model faces: its front, a unit vector across its up axis.

    Animals and people are mirror-symmetric about a vertical plane that holds their facing
    (a wolf's spine, a person's nose). That plane is found by reflecting samples of the
    surface across vertical planes through their centroid, every six degrees and then to a
    degree around the best, and keeping the plane whose mirror image lies nearest the surface (mean
    nearest-neighbour distance). The facing lies in it, across the up axis. Its sign follows
    the file's convention (:data:`CONVENTIONAL_FRONT`: glTF faces +Z) when the plane holds the
    conventional front; otherwise the model does not follow the convention, and the front is
    the end that carries more of the upper half of the surface (an animal's head and neck,
    against a tail that is thin even when it is raised).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    up : {"y", "z", "x"}

    Returns
    -------
    (3,) float64
        A unit vector perpendicular to the up axis; the conventional front for an empty or flat
        mesh. Deterministic (seeded sampling).
    """
    from scipy.spatial import cKDTree

    if up not in _UP:
        raise ValueError(f"unknown up axis {up!r}; use x, y or z")
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    conventional = np.array(CONVENTIONAL_FRONT[up])
    if len(faces) == 0 or not np.isfinite(vertices).all():
        return conventional
    # Work in the frame where up is +Y and the conventional front +Z.
    frame = _UP[up]
    points = _surface_samples(vertices @ frame.T, faces, _FACING_SAMPLES, np.random.default_rng(0))
    centred = points - points.mean(axis=0)
    scale = float(np.linalg.norm(centred.std(axis=0)))
    if scale == 0.0:
        return conventional
    tree = cKDTree(centred)

    def mirror_error(degrees, points):
        theta = np.radians(degrees)
        normal = np.array([np.cos(theta), 0.0, np.sin(theta)])
        mirrored = points - 2.0 * np.outer(points @ normal, normal)
        return float(tree.query(mirrored)[0].mean())

    few = centred[:_FACING_COARSE_SAMPLES]
    coarse = np.arange(0.0, 180.0, _FACING_COARSE_STEP)
    best = float(coarse[int(np.argmin([mirror_error(a, few) for a in coarse]))])
    fine = best + np.arange(-_FACING_COARSE_STEP + 1.0, _FACING_COARSE_STEP, 1.0)
    best = float(fine[int(np.argmin([mirror_error(a, centred) for a in fine]))])
    theta = np.radians(best)
    # The facing: in the mirror plane, across up (the plane's normal turned by 90 degrees).
    front = np.array([np.sin(theta), 0.0, -np.cos(theta)])
    if abs(front[2]) >= np.sqrt(0.5):
        front *= np.sign(front[2])
    else:
        height = centred[:, 1]
        upper = height > (height.max() + height.min()) / 2.0
        if float((centred[upper] @ front).mean()) < 0.0:
            front = -front
    front[np.abs(front) < 1e-12] = 0.0
    return frame.T @ front


def _camera(view: str, up: str, front=None) -> np.ndarray:
    """``(3, 3)`` rows: image right, image up, towards the viewer, in model coordinates."""
    if view not in VIEWS:
        raise ValueError(f"unknown view {view!r}; use one of {', '.join(VIEWS)}")
    if up not in _UP:
        raise ValueError(f"unknown up axis {up!r}; use x, y or z")
    right, upward = (np.array(v) for v in VIEWS[view])
    frame = np.stack([right, upward, np.cross(right, upward)])
    to_y_up = _UP[up]
    if front is not None:
        # Turn the model about its up axis so that its front faces +Z.
        f = to_y_up @ np.asarray(front, dtype=np.float64).reshape(3)
        f = np.array([f[0], 0.0, f[2]])
        length = np.linalg.norm(f)
        if length > 0:
            f /= length
            turn = np.array([[f[2], 0.0, -f[0]], [0.0, 1.0, 0.0], [f[0], 0.0, f[2]]])
            to_y_up = turn @ to_y_up
    return frame @ to_y_up


def project(points: np.ndarray, view: str = "front", up: str = "y", front=None) -> np.ndarray:
    """Orthographic projection of ``(k, 3)`` points into a view.

    Parameters
    ----------
    points : (k, 3) float
    view : {"front", "back", "side", "top"}
    up : {"y", "z", "x"}
        The model's up axis.
    front : (3,) float, optional
        The direction the model faces (:func:`facing`); by default the file's convention
        (:data:`CONVENTIONAL_FRONT`).

    Returns
    -------
    (k, 3) float64
        Image x, image y, and depth (larger is nearer the camera).
    """
    return np.asarray(points, dtype=np.float64).reshape(-1, 3) @ _camera(view, up, front).T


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
               supersample: int = SUPERSAMPLE, front="auto", joint_labels: bool = False,
               vertex_weights=None) -> str:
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
    front : "auto", (3,) float or None
        The direction the model faces, which the views follow ("front" looks at its face):
        ``"auto"`` finds it (:func:`facing`), ``None`` takes the file's convention
        (:data:`CONVENTIONAL_FRONT`).
    joint_labels : bool
        Write each joint's name (small) beside it, for the first skeleton.
    vertex_weights : (n,) float, optional
        Colour the mesh by these values in ``[0, 1]`` (a joint's skin weights) on the
        :data:`WEIGHT_COLOURS` ramp, interpolated across each triangle, shaded, with a colour
        bar; by default the mesh is light grey.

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
    if isinstance(front, str):
        if front != "auto":
            raise ValueError(f"front must be 'auto', a vector or None, got {front!r}")
        front = facing(vertices, faces, up) if len(faces) else None
    colours = None
    if vertex_weights is not None:
        vertex_weights = np.asarray(vertex_weights, dtype=np.float64).ravel()
        if len(vertex_weights) != len(vertices):
            raise ValueError(f"vertex_weights has {len(vertex_weights)} values for "
                             f"{len(vertices)} vertices")
        colours = weight_colours(vertex_weights)

    width, height = view_size * len(views), view_size
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, facecolor="white")
    FigureCanvasAgg(fig)
    top_margin = 0.09 if title else 0.02
    bottom_margin = 0.07 if any(l for _, _, l in skeletons) or colours is not None else 0.02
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
        camera = _camera(view, up, front)

        projected = vertices @ camera.T if len(vertices) else np.zeros((1, 3))
        lo = projected[:, :2].min(axis=0)
        hi = projected[:, :2].max(axis=0)
        for skeleton, _, _ in skeletons:
            p = project(_skeleton_arrays(skeleton)[0], view, up, front)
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
            toward = np.abs(normals @ camera[2])
            # Light grey, brighter where the triangle faces the camera, with a little light
            # from the upper left to keep overlapping parts apart.
            key = np.clip(normals @ (camera.T @ np.array([-0.4, 0.5, 0.77])), 0.0, 1.0)
            shade = np.clip(0.50 + 0.30 * toward + 0.15 * key, 0.0, 1.0)
            image, face_at = rasterize(corners, xyz[:, :, 2], shade, pixels, pixels)
            covered = np.isfinite(image).astype(np.float32)
            value = np.where(covered > 0, image, 0.0).astype(np.float32)
            if colours is None:
                # Light grey with a cool tint.
                tinted = value[:, :, None] * np.array([0.97, 0.98, 1.0], dtype=np.float32)
            else:
                # The weight colours interpolated at each sample, lit by its triangle's shade
                # (brightened so that the ramp's ends stay recognisable).
                tinted = _interpolated_colours(corners, face_at, faces, colours)
                tinted *= (0.45 + 0.55 * value)[:, :, None]
            # Box-filter the samples down to pixels (alpha-weighted colour), then hand
            # matplotlib 8-bit RGBA at about its final size.
            f = supersample
            alpha = sum(covered[i::f, j::f] for i in range(f) for j in range(f)) / (f * f)
            rgba = np.empty(alpha.shape + (4,), dtype=np.uint8)
            for channel in range(3):
                plane = tinted[:, :, channel]
                total = sum(plane[i::f, j::f] for i in range(f) for j in range(f)) / (f * f)
                colour = np.divide(total, alpha, out=np.ones_like(total), where=alpha > 0)
                rgba[:, :, channel] = np.round(np.clip(colour, 0, 1) * 255)
            rgba[:, :, 3] = np.round(alpha * 255)
            ax.imshow(rgba, extent=(xmin, xmax, ymin, ymax), origin="upper",
                      interpolation="nearest", zorder=1)

        for index, (skeleton, colour, label) in enumerate(skeletons):
            positions, bones = _skeleton_arrays(skeleton)
            p = project(positions, view, up, front)
            # Earlier skeletons are drawn wider and below later ones, so that where two
            # coincide both still show.
            widen = 1.0 + 0.6 * (len(skeletons) - 1 - index)
            if len(bones):
                segments = np.stack([p[bones[:, 0], :2], p[bones[:, 1], :2]], axis=1)
                ax.add_collection(LineCollection(segments, colors=colour,
                                                 linewidths=1.8 * widen, zorder=3 + 2 * index))
            ax.scatter(p[:, 0], p[:, 1], s=marker * widen ** 2, c=[colour], edgecolors="white",
                       linewidths=0.6, zorder=4 + 2 * index)
            if joint_labels and index == 0:
                _label_joints(ax, p, getattr(skeleton, "names", None), view_size, xmin, xmax)

        ax.set_xlim(xmin, xmax)
        ax.set_ylim(ymin, ymax)
        ax.set_aspect("equal", adjustable="box")
        ax.text(0.02, 0.98, view, transform=ax.transAxes, va="top", ha="left", fontsize=9,
                color="0.35")

    if title:
        fig.suptitle(title, fontsize=11, y=0.995, va="top")
    if colours is not None:
        _weight_bar(fig, bottom_margin)
    labelled = [(c, l) for _, c, l in skeletons if l]
    if labelled:
        from matplotlib.lines import Line2D

        handles = [Line2D([], [], color=c, marker="o", markeredgecolor="white", linewidth=2.0)
                   for c, _ in labelled]
        fig.legend(handles, [l for _, l in labelled], loc="lower left" if colours is not None
                   else "lower center", ncol=len(labelled), frameon=False, fontsize=9)
    if hasattr(path, "write"):  # a file object, e.g. io.BytesIO
        fig.savefig(path, format="png", dpi=dpi, facecolor="white", metadata={"Software": None})
        return path
    import io

    from .io.atomic import atomic_write

    # Drawn in memory, then written atomically: a failed write leaves no partial PNG.
    path = os.fspath(path)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, facecolor="white", metadata={"Software": None})
    atomic_write(path, [buffer.getvalue()])
    return path


def _interpolated_colours(corners, face_at, faces, colours) -> np.ndarray:
    """``(h, w, 3) float32`` vertex colours interpolated (barycentric) at each sample's centre."""
    height, width = face_at.shape
    out = np.zeros((height, width, 3), dtype=np.float32)
    rows, cols = np.nonzero(face_at >= 0)
    if not len(rows):
        return out
    t = face_at[rows, cols]
    a, b, c = corners[t, 0], corners[t, 1], corners[t, 2]
    sx, sy = cols + 0.5, rows + 0.5
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    l0 = ((b[:, 0] - sx) * (c[:, 1] - sy) - (b[:, 1] - sy) * (c[:, 0] - sx)) / area
    l1 = ((c[:, 0] - sx) * (a[:, 1] - sy) - (c[:, 1] - sy) * (a[:, 0] - sx)) / area
    bary = np.clip(np.stack([l0, l1, 1.0 - l0 - l1], axis=1), 0.0, 1.0)
    bary /= bary.sum(axis=1, keepdims=True)
    out[rows, cols] = np.einsum("nk,nkc->nc", bary, colours[faces[t]])
    return out


def _label_joints(ax, projected, names, view_size, xmin, xmax) -> None:
    """Each joint's name in small type beside it, outlined in white to read over the mesh;
    left of the joint in the right-hand fifth of the panel, so that it stays inside."""
    import matplotlib.patheffects as effects

    if names is None:
        return
    offset = 0.012 * (xmax - xmin)
    size = max(4.5, 5.5 * view_size / 480.0)
    for (x, y, _), name in zip(projected, names):
        flip = x > xmin + 0.8 * (xmax - xmin)
        ax.text(x - offset if flip else x + offset, y + offset, str(name), fontsize=size,
                color="0.1", zorder=20, ha="right" if flip else "left", va="bottom",
                clip_on=True, path_effects=[effects.withStroke(linewidth=1.6, foreground="white")])


def _weight_bar(fig, bottom_margin) -> None:
    """A small colour bar, weight 0 to 1, at the bottom right."""
    from matplotlib.colors import LinearSegmentedColormap
    from matplotlib.cm import ScalarMappable

    cmap = LinearSegmentedColormap.from_list("forcerig_weights", list(WEIGHT_COLOURS))
    bar = fig.add_axes((0.70, bottom_margin * 0.35, 0.25, bottom_margin * 0.3))
    fig.colorbar(ScalarMappable(cmap=cmap), cax=bar, orientation="horizontal", ticks=[0, 0.5, 1])
    bar.tick_params(labelsize=7, length=2, pad=1)
    bar.set_title("skin weight", fontsize=7, pad=2)
