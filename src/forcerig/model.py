"""Stage 1: load a mesh file, merge it into one model, normalise it into the unit cube.

The paper (§3, first paragraph) takes "triangulated polygonal models, which may contain single or
multiple individual parts" and scales them "so that its bounding box lies just inside an unit
cube". Everything inside forcerig runs in that unit cube; everything that leaves the library is
mapped back with :meth:`Model.to_input`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numba
import numpy as np

from .errors import InputError
from .kernels import stable_order

SUPPORTED_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def read_only(array: np.ndarray) -> np.ndarray:
    """``array`` as a C-contiguous array that cannot be written: the arrays of every frozen
    result (a copy only when it is not contiguous already)."""
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Model:
    """A triangle mesh merged into one model and normalised into the unit cube.

    Attributes
    ----------
    vertices : (n, 3) float64
        Merged vertices (exact duplicates of the input joined) in unit-cube coordinates.
    faces : (m, 3) int64
        Triangles over ``vertices``, in the input's face order, each part oriented consistently
        and outward where the part is closed (so winding numbers are +1 inside).
    part : (m,) int32
        Which connected part each triangle belongs to, numbered by first appearance: faces are
        connected across edges that exactly two of them share (see :func:`_parts`), so meshes
        of a scene, overlapping closed pieces and pieces glued along non-manifold seams are
        separate parts.
    input_vertices : (n_in, 3) float64
        The input's vertices in its own coordinates and order; outputs refer to these.
    input_faces : (m, 3) int64
        The triangles over ``input_vertices``.
    merged_index : (n_in,) int64
        For each input vertex, its merged vertex: ``vertices[merged_index]`` is the input in
        unit coordinates.
    scale : float
        ``unit = (input - offset) * scale``.
    offset : (3,) float64
        See ``scale``.
    source : str
        The file the model came from, or a short description for in-memory meshes.
    uv : (n_in, 2) float64 or None
        Texture coordinates of the input vertices, where the input had them.
    visual : object or None
        The input's trimesh visual (materials, textures), kept for export.
    """

    vertices: np.ndarray
    faces: np.ndarray
    part: np.ndarray
    input_vertices: np.ndarray
    input_faces: np.ndarray
    merged_index: np.ndarray
    scale: float
    offset: np.ndarray
    source: str
    uv: np.ndarray | None = None
    visual: object | None = field(default=None, repr=False)

    @property
    def n_parts(self) -> int:
        """Number of connected parts."""
        return int(self.part.max()) + 1 if len(self.part) else 0

    def to_input(self, points: np.ndarray) -> np.ndarray:
        """Map ``(k, 3)`` unit-cube points back to the input's coordinates."""
        return np.asarray(points, dtype=np.float64) / self.scale + self.offset

    def to_unit(self, points: np.ndarray) -> np.ndarray:
        """Map ``(k, 3)`` points in the input's coordinates into the unit cube."""
        return (np.asarray(points, dtype=np.float64) - self.offset) * self.scale

    def length_to_input(self, lengths):
        """Convert lengths measured in the unit cube to the input's units."""
        return np.asarray(lengths, dtype=np.float64) / self.scale


def load(mesh, *, source: str | None = None) -> Model:
    """Read a mesh and normalise it into the unit cube (paper §3).

    Parameters
    ----------
    mesh : str, os.PathLike, trimesh.Trimesh, trimesh.Scene, or (vertices, faces) tuple
        A file (OBJ, PLY, STL, OFF, GLB/glTF), or a mesh already in memory. A scene of several
        meshes is merged into one model with its node transforms applied.
    source : str, optional
        Name used in messages; defaults to the file name.

    Returns
    -------
    Model
        The merged, normalised model. The input is never modified.

    Raises
    ------
    InputError
        The file is missing or unreadable; is binary where its format is text (or UTF-16);
        disagrees with its own header (counts, sizes), is truncated, or has face indices that
        point to no vertex; the mesh is empty, has no faces, has NaN or infinite coordinates or
        coordinates beyond 32-bit floats (what glTF stores), or is flat (all its faces in one
        plane, whatever its orientation). Text files are read as UTF-8 (a byte-order mark is
        dropped), else as Latin-1, so a comment in another encoding does not stop a mesh.

    References
    ----------
    .. [1] Liu, Wu, Ma, Liang, Ouhyoung. Automatic Animation Skeleton Construction Using
       Repulsive Force Field. Pacific Graphics 2003, §3.
    """
    if isinstance(mesh, Model):
        return mesh
    vertices, faces, uv, visual, source = read_mesh(mesh, source)
    return _build_model(vertices, faces, uv, visual, source)


def read_mesh(mesh, source):
    """The mesh as read, before merging and normalisation: ``(vertices, faces, uv, visual,
    source)``, from a path or an object :func:`load` takes (uv and visual None when the file
    carries none); every read problem an :class:`~forcerig.errors.InputError` naming
    ``source``."""
    if isinstance(mesh, (str, os.PathLike)):
        path = os.fspath(mesh)
        source = source or path
        if not os.path.exists(path):
            raise InputError("no such file", source)
        if os.path.isdir(path):
            raise InputError("is a directory, not a mesh file", source)
        suffix = os.path.splitext(path)[1].lower()
        if suffix not in SUPPORTED_SUFFIXES:
            raise InputError(
                f"unsupported file type {suffix!r}; use one of {', '.join(SUPPORTED_SUFFIXES)}",
                source,
            )
        from . import formats

        data = formats.read_bytes(path, source)
        if not data:
            raise InputError("the file is empty", source)
        loaded = _read_file(path, suffix, data, source)
        if isinstance(loaded, tuple):
            return loaded[0], loaded[1], None, None, source
    else:
        loaded = mesh
        source = source or f"<{type(mesh).__name__}>"
    import trimesh

    if isinstance(loaded, (tuple, list)) and len(loaded) == 2:
        try:
            vertices = np.array(loaded[0], dtype=np.float64)
            faces = np.array(loaded[1], dtype=np.int64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"cannot read (vertices, faces): {exc}", source) from None
        if faces.ndim == 2 and faces.shape[1] > 3 and len(faces):
            faces = _fan(faces)
        return vertices, faces, None, None, source
    if isinstance(loaded, trimesh.Scene):
        meshes = [g for g in _scene_meshes(loaded)]
        if not meshes:
            points = sum(len(getattr(g, "vertices", ())) for g in loaded.geometry.values())
            if points:
                raise InputError(f"has no faces ({points} vertices and no triangles): a point "
                                 "cloud or line drawing cannot be rigged", source)
            raise InputError("holds no triangle mesh (the file is empty or not a mesh)",
                             source)
        loaded = meshes[0] if len(meshes) == 1 else _concatenate(meshes)
    if isinstance(loaded, trimesh.PointCloud) or (
            not isinstance(loaded, trimesh.Trimesh) and hasattr(loaded, "vertices")):
        raise InputError(f"has no faces ({len(loaded.vertices)} vertices and no triangles): a "
                         "point cloud or line drawing cannot be rigged", source)
    if not isinstance(loaded, trimesh.Trimesh):
        raise InputError(f"holds no triangle mesh (read a {type(loaded).__name__})", source)
    vertices = np.array(loaded.vertices, dtype=np.float64)
    faces = np.array(loaded.faces, dtype=np.int64)
    uv = None
    visual = getattr(loaded, "visual", None)
    if visual is not None and loaded is mesh:
        # A mesh passed in memory: keep a copy, so that nothing done to the model's visual
        # (materials, textures, at export) reaches the caller's mesh.
        visual = visual.copy()
    if visual is not None and getattr(visual, "kind", None) == "texture":
        raw_uv = getattr(visual, "uv", None)
        if raw_uv is not None and len(raw_uv) == len(vertices):
            uv = np.array(raw_uv, dtype=np.float64)
    return vertices, faces, uv, visual, source


def _read_file(path: str, suffix: str, data: bytes, source: str):
    """The mesh in the bytes of ``path``: ``(vertices, faces)`` for a plain OBJ, else what
    trimesh reads, once :mod:`forcerig.formats` has checked the bytes against the format."""
    from . import formats

    kwargs = {"process": False}
    if suffix == ".obj":
        data = formats.strip_bom(data)
        if len(data) <= _PLAIN_OBJ_MAX_BYTES:
            plain = _plain_obj_arrays(data)
            if plain is not None:
                return plain
        text = formats.decode_text(data, "OBJ", source)
        encoded = text.encode("utf-8")
        if not _obj_faces_clean(np.frombuffer(encoded, dtype=np.uint8)):
            formats.check_obj(text, source)  # finds the line at fault and says what it is
        try:
            return formats.trimesh_load(encoded, "obj", path, source, maintain_order=True,
                                        **kwargs)
        except InputError:
            formats.check_obj_numbers(text, source)  # name the line, where one is to blame
            raise
    if suffix == ".off":
        text = formats.decode_text(data, "OFF", source)
        formats.check_off(text, source)
        return formats.trimesh_load(text.encode("utf-8"), "off", path, source, **kwargs)
    if suffix == ".ply":
        counts, ascii_body = formats.check_ply(data, source)
        try:
            loaded = formats.trimesh_load(data, "ply", path, source, **kwargs)
        except InputError:
            if ascii_body is not None:
                formats.check_ply_numbers(ascii_body, source)
            raise
        n_vertices = len(getattr(loaded, "vertices", ()))
        if "vertex" in counts and hasattr(loaded, "vertices") and n_vertices != counts["vertex"]:
            raise InputError(f"the header declares {counts['vertex']} vertices but the data "
                             f"holds {n_vertices}: the file disagrees with its header", source)
        return loaded
    if suffix == ".stl":
        return formats.trimesh_load(formats.check_stl(data, source), "stl", path, source,
                                    **kwargs)
    if suffix == ".gltf":
        return formats.trimesh_load(formats.check_gltf(data, path, source), "gltf", path,
                                    source, **kwargs)
    return formats.trimesh_load(formats.check_glb(data, path, source), "glb", path, source,
                                **kwargs)


@numba.njit(cache=True)
def _obj_faces_clean(text):
    """Whether every face of OBJ text (bytes) is sound, in one pass: three or more corners,
    each ``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn`` of ASCII integers, none 0, a negative
    (relative) index within the lines before it, a positive one within the file's count, and
    at least one vertex line. False for anything else or unusual (then
    :func:`forcerig.formats.check_obj` reads the lines in Python, to name the fault), where
    the Python check took seconds on a file of 268k faces.
    """
    n = text.shape[0]
    counts = np.zeros(3, dtype=np.int64)  # v, vt, vn lines so far
    largest = np.zeros(3, dtype=np.int64)
    i = 0
    while i < n:
        j = i
        while j < n and text[j] != 10:
            j += 1
        if j - i >= 2 and text[i] == 118:  # v
            c = text[i + 1]
            if c == 32 or c == 9:
                counts[0] += 1
            elif j - i >= 3 and (text[i + 2] == 32 or text[i + 2] == 9):
                if c == 116:
                    counts[1] += 1
                elif c == 110:
                    counts[2] += 1
        elif j - i >= 2 and text[i] == 102 and (text[i + 1] == 32 or text[i + 1] == 9):
            corners = 0
            at = i + 2
            while at < j:
                c = text[at]
                if c == 35:  # a comment ends the face
                    break
                if c == 32 or c == 9 or c == 13 or c == 11 or c == 12:
                    at += 1
                    continue
                slot = 0
                while True:  # one corner: up to three slots split by '/'
                    negative = False
                    if at < j and text[at] == 45:
                        negative = True
                        at += 1
                    digits = 0
                    value = 0
                    while at < j and 48 <= text[at] <= 57:
                        if digits > 15:
                            return False
                        value = value * 10 + (text[at] - 48)
                        digits += 1
                        at += 1
                    if digits == 0:
                        if negative or slot == 0:
                            return False
                    elif value == 0:
                        return False
                    elif negative:
                        if value > counts[slot]:
                            return False
                    elif value > largest[slot]:
                        largest[slot] = value
                    if at < j and text[at] == 47:
                        slot += 1
                        if slot > 2:
                            return False
                        at += 1
                        continue
                    break
                if at < j:
                    c = text[at]
                    if not (c == 32 or c == 9 or c == 13 or c == 11 or c == 12 or c == 35):
                        return False
                corners += 1
            if corners < 3:
                return False
        i = j + 1
    if counts[0] == 0:
        return False
    for k in range(3):
        if largest[k] > counts[k]:
            return False
    return True


#: Plain OBJ files bigger than this go to trimesh (the fast reader holds all lines at once).
_PLAIN_OBJ_MAX_BYTES = 1 << 30
# np.fromstring reads the coordinates of a smaller file in under 10 ms, which the kernels would
# save less of than compiling them costs a first run (about a second): they read larger ones.
_KERNEL_COORDINATES_MIN_BYTES = 1 << 20


def _read_plain_obj(path: str):
    """Vertices and faces of an OBJ file that holds nothing but ``v x y z`` lines followed by
    ``f a b c`` lines (positive 1-based indices), comments and blank lines; None otherwise.

    Such a file has no materials, texture coordinates, normals, groups or polygons, so what
    trimesh makes of it is just these arrays (and a visual without colours, which nothing
    uses): reading them directly gives the same arrays, bit for bit (both parse the floats
    with C's correctly rounded ``strtod``), without importing trimesh, which is a good part of
    a command-line run's start-up. Anything else is left to trimesh.
    """
    if os.path.getsize(path) > _PLAIN_OBJ_MAX_BYTES:
        return None
    with open(path, "rb") as handle:
        return _plain_obj_arrays(handle.read())


def _plain_obj_arrays(data: bytes):
    """:func:`_read_plain_obj` of the file's bytes."""
    import re
    import warnings

    if b"#" in data:
        data = re.sub(rb"#[^\n]*", b"", data)
    n_v, n_f, split = _plain_obj_layout(np.frombuffer(data, dtype=np.uint8))
    if n_v <= 0 or n_f <= 0:
        return None  # other kinds of line, or vertices after faces: trimesh's job
    vertex_text, face_text = data[:split], data[split:]
    if not face_text.translate(None, b"f \r\n").isdigit():
        return None  # "a/b/c" corners, signs: trimesh's job
    vertices = None
    if len(vertex_text) >= _KERNEL_COORDINATES_MIN_BYTES:
        vertices = _parse_coordinates(vertex_text, 3 * n_v)
    if vertices is None:  # a small file, or a number off the kernels' paths ("nan")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # older numpy warns and stops short: counted
                vertices = np.fromstring(vertex_text.replace(b"v", b" ").decode("ascii"),
                                         sep=" ")
        except ValueError:  # unparsable text (numpy 2 raises), or not ASCII
            return None
    # The indices are digits only (checked above): a kernel reads them in a fraction of
    # np.fromstring's time.
    faces = _parse_indices(np.frombuffer(face_text, dtype=np.uint8), 3 * n_f)
    if len(vertices) != 3 * n_v or len(faces) != 3 * n_f:
        return None
    vertices = vertices.reshape(-1, 3)
    faces = faces.reshape(-1, 3) - 1
    if faces.min() < 0 or faces.max() >= len(vertices):
        return None  # let trimesh decide what a file with bad indices means
    return vertices, faces


@numba.njit(cache=True)
def _plain_obj_layout(text):
    """``(n_v, n_f, split)`` of OBJ text made of ``v x y z`` lines, then ``f a b c`` lines:
    their counts and the offset of the first ``f`` line; ``n_v = -1`` for anything else.

    Every line with content must start with its one-letter marker at its first byte and hold
    four whitespace-separated tokens (a line of 3 or 5 is another kind of file); blank lines
    may only be empty, ``\\r`` ended. One pass over the bytes, where splitting the text into
    tokens first made a Python object of every number.
    """
    n = text.shape[0]
    n_v = 0
    n_f = 0
    split = -1
    i = 0
    while i < n:
        j = i
        while j < n and text[j] != 10:
            j += 1
        tokens = 0
        in_token = False
        for at in range(i, j):
            c = text[at]
            if c == 32 or c == 9 or c == 11 or c == 12 or c == 13:
                in_token = False
            elif not in_token:
                tokens += 1
                in_token = True
        first = text[i] if i < j else 10
        if tokens == 0:
            if first != 10 and first != 13:
                return -1, 0, 0  # a line of blanks
        else:
            second = text[i + 1] if i + 1 < j else 10
            marker_alone = second == 32 or second == 9 or second == 11 or second == 12
            if tokens != 4 or not marker_alone:
                return -1, 0, 0
            if first == 118 and n_f == 0:
                n_v += 1
            elif first == 102:
                if n_f == 0:
                    split = i
                n_f += 1
            else:
                return -1, 0, 0  # another marker, or a vertex after the faces
        i = j + 1
    return n_v, n_f, split


# Powers of ten that float64 holds exactly (10**22 is the largest), and 10**k and 5**k as
# 128-bit integers (high and low 64 bits) for the exact comparisons of _nearest_quotients.
_EXACT_POWERS_OF_TEN = np.array([10.0 ** k for k in range(23)])
_MAX_QUOTIENT_POWER = 30
_POWERS_OF_TEN_HIGH = np.array([10 ** k >> 64 for k in range(23)], dtype=np.uint64)
_POWERS_OF_TEN_LOW = np.array([10 ** k & (2 ** 64 - 1) for k in range(23)], dtype=np.uint64)
_POWERS_OF_FIVE_HIGH = np.array([5 ** k >> 64 for k in range(_MAX_QUOTIENT_POWER + 1)],
                                dtype=np.uint64)
_POWERS_OF_FIVE_LOW = np.array([5 ** k & (2 ** 64 - 1) for k in range(_MAX_QUOTIENT_POWER + 1)],
                               dtype=np.uint64)


def _parse_coordinates(text: bytes, count: int):
    """The ``count`` numbers of OBJ ``v`` lines as float64, each as C's ``strtod`` rounds it,
    or None when one is off both kernels' paths (the caller then uses ``np.fromstring``)."""
    values, slow, mantissas, powers, exact = _parse_decimals(
        np.frombuffer(text, dtype=np.uint8), count)
    if not exact:
        return None
    if len(slow):  # 16 to 18 digits, as repr prints them: a kernel compiled only when needed
        quotients, exact = _nearest_quotients(mantissas, powers)
        if not exact:
            return None
        values[slow] = np.copysign(quotients, values[slow])
    return values


@numba.njit(cache=True)
def _parse_decimals(text, count):
    """Decimal numbers separated by ``v`` and whitespace, each correctly rounded or left to
    :func:`_nearest_quotients`.

    A number ``[-+]digits[.digits][(e|E)[-+]digits]`` whose digits make an integer ``m`` below
    2**53 and whose decimal exponent ``k`` is within 22 of zero is ``m * 10**k`` or
    ``m / 10**-k`` of two exact float64 values, which one IEEE operation rounds correctly,
    so it equals C's ``strtod`` (Clinger's fast path). One of 16 to 18 digits, or with ``k``
    down to -30, is returned as ``(m, -k)`` with its position (its value there is 1 or -1,
    for the sign). Any other token (more digits, larger exponents, ``nan``, a stray letter),
    or a count other than ``count``, gives ``exact = False``.

    Returns
    -------
    values : (count,) float64
    slow : (s,) int64
        Positions of the numbers left to :func:`_nearest_quotients`,
    mantissas : (s,) uint64
    powers : (s,) int64
        and their ``m`` and ``-k``.
    exact : bool
    """
    out = np.empty(count, dtype=np.float64)
    slow = np.empty(count, dtype=np.int64)
    mantissas = np.empty(count, dtype=np.uint64)
    powers = np.empty(count, dtype=np.int64)
    n = 0
    n_slow = 0
    i = 0
    size = text.shape[0]
    exact = True
    while i < size:
        c = text[i]
        if c == 118 or c == 32 or c == 9 or c == 10 or c == 13:  # v, space, tab, \n, \r
            i += 1
            continue
        negative = c == 45
        if c == 45 or c == 43:  # - +
            i += 1
        mantissa = 0
        digits = 0  # significant digits
        exponent = 0
        seen = False
        for fraction in range(2):
            while i < size and 48 <= text[i] <= 57:
                if mantissa or text[i] != 48:
                    digits += 1
                if digits <= 18:
                    mantissa = mantissa * 10 + (text[i] - 48)
                    exponent -= fraction
                seen = True
                i += 1
            if fraction == 1 or i >= size or text[i] != 46:  # .
                break
            i += 1
        if i < size and (text[i] == 101 or text[i] == 69):  # e E
            i += 1
            sign = 1
            if i < size and (text[i] == 45 or text[i] == 43):
                sign = -1 if text[i] == 45 else 1
                i += 1
            power = 0
            start = i
            while i < size and 48 <= text[i] <= 57 and i - start < 6:
                power = power * 10 + (text[i] - 48)
                i += 1
            seen = seen and i > start
            exponent += sign * power
        if (not seen or digits > 18 or n >= count
                or (i < size and not (text[i] == 32 or text[i] == 9 or text[i] == 10
                                      or text[i] == 13))):
            exact = False
            break
        if (digits <= 15 or mantissa == 0) and -22 <= exponent <= 22:
            value = float(mantissa)
            if exponent >= 0:
                value = value * _EXACT_POWERS_OF_TEN[exponent]
            else:
                value = value / _EXACT_POWERS_OF_TEN[-exponent]
        elif -_MAX_QUOTIENT_POWER <= exponent < 0:
            value = 1.0
            slow[n_slow] = n
            mantissas[n_slow] = mantissa
            powers[n_slow] = -exponent
            n_slow += 1
        else:
            exact = False
            break
        out[n] = -value if negative else value
        n += 1
    return out, slow[:n_slow], mantissas[:n_slow], powers[:n_slow], exact and n == count


@numba.njit(cache=True)
def _nearest_quotients(mantissas, powers):
    """``m / 10**p`` correctly rounded (ties to even) for each ``0 < m < 2**60`` and
    ``0 < p <= 30``, and whether every exact comparison fitted in 128 bits.

    A first guess, a few units in the last place away at most, is moved one place at a time
    until the exact quotient lies between the midpoints to its neighbours. ``m / 10**p``
    against a midpoint ``(2M + 1) 2**(E - 1)`` is ``m 2**(1 - E)`` against ``(2M + 1) 10**p``,
    two integers below ``10**22 2**54 < 2**128``; beyond ``p = 22``, ``m 2**(1 - E - p)``
    against ``(2M + 1) 5**p``. The integers are (high, low) pairs of uint64, multiplied in
    32-bit halves.
    """
    out = np.empty(len(mantissas))
    mask = np.uint64(0xFFFFFFFF)
    thirty_two = np.uint64(32)
    for t in range(len(mantissas)):
        m = mantissas[t]
        p = powers[t]
        if p <= 22:
            guess = float(m) / _EXACT_POWERS_OF_TEN[p]
            ten_high, ten_low, scale = _POWERS_OF_TEN_HIGH[p], _POWERS_OF_TEN_LOW[p], 0
        else:
            guess = float(m) / 10.0 ** p
            ten_high, ten_low, scale = _POWERS_OF_FIVE_HIGH[p], _POWERS_OF_FIVE_LOW[p], p
        bits = 0
        while (m >> np.uint64(bits)) != 0:
            bits += 1
        settled = False
        for _ in range(8):
            fraction, exponent = math.frexp(guess)
            mantissa = np.uint64(fraction * 9007199254740992.0)  # guess = M 2**(exponent - 53)
            ulp = math.ldexp(1.0, exponent - 53)
            power_of_two = mantissa == np.uint64(4503599627370496)
            shift = 54 - exponent - scale  # 1 - E (- p); one more for (4M - 1) below 2**k
            if shift < 1 or bits + shift + (1 if power_of_two else 0) > 128:
                return out, False
            # The sign of m 2**shift - factor 10**p, for the upper midpoint (factor 2M + 1,
            # side 0) and the lower one (2M - 1, or 4M - 1 with one more shift, side 1).
            above, below = 0, 0
            for side in range(2):
                if side == 0:
                    factor, s = np.uint64(2) * mantissa + np.uint64(1), shift
                elif power_of_two:
                    factor, s = np.uint64(4) * mantissa - np.uint64(1), shift + 1
                else:
                    factor, s = np.uint64(2) * mantissa - np.uint64(1), shift
                if s >= 64:
                    m_high, m_low = m << np.uint64(s - 64), np.uint64(0)
                else:
                    m_high, m_low = m >> np.uint64(64 - s), m << np.uint64(s)
                # factor * (ten_high 2**64 + ten_low): the low product in 32-bit halves.
                a_lo, a_hi = factor & mask, factor >> thirty_two
                b_lo, b_hi = ten_low & mask, ten_low >> thirty_two
                lo_lo = a_lo * b_lo
                hi_lo = a_hi * b_lo
                middle = (lo_lo >> thirty_two) + (hi_lo & mask) + a_lo * b_hi
                low = (middle << thirty_two) | (lo_lo & mask)
                high = a_hi * b_hi + (hi_lo >> thirty_two) + (middle >> thirty_two) \
                    + factor * ten_high
                sign = 0
                if m_high != high:
                    sign = 1 if m_high > high else -1
                elif m_low != low:
                    sign = 1 if m_low > low else -1
                if side == 0:
                    above = sign
                else:
                    below = sign
            odd = (mantissa & np.uint64(1)) == np.uint64(1)
            if above > 0 or (above == 0 and odd):
                guess += ulp
            elif below < 0 or (below == 0 and odd):
                guess -= 0.5 * ulp if power_of_two else ulp
            else:
                settled = True
                break
        if not settled:
            return out, False
        out[t] = guess
    return out, True


@numba.njit(cache=True)
def _parse_indices(text, count):
    """The runs of ASCII digits of ``text`` as int64, or an empty array if there are not
    ``count`` of them or one is too large for int64 (then no vertex has that index anyway)."""
    out = np.empty(count, dtype=np.int64)
    n = 0
    value = 0
    in_run = False
    largest = (np.iinfo(np.int64).max - 9) // 10
    for i in range(text.shape[0] + 1):
        c = text[i] if i < text.shape[0] else 32
        if 48 <= c <= 57:
            if value > largest:
                return np.empty(0, dtype=np.int64)
            value = value * 10 + (c - 48)
            in_run = True
        elif in_run:
            if n == count:
                return np.empty(0, dtype=np.int64)
            out[n] = value
            n += 1
            value = 0
            in_run = False
    if n != count:
        return np.empty(0, dtype=np.int64)
    return out


def _fan(polygons: np.ndarray) -> np.ndarray:
    """Triangulate ``(m, k)`` convex polygons into ``(m * (k - 2), 3)`` fans, in order."""
    k = polygons.shape[1]
    tris = np.stack([np.stack([polygons[:, 0], polygons[:, i], polygons[:, i + 1]], axis=1)
                     for i in range(1, k - 1)], axis=1)
    return tris.reshape(-1, 3)


def _scene_meshes(scene):
    import trimesh

    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geometry = scene.geometry[name]
        if isinstance(geometry, trimesh.Trimesh) and len(geometry.faces):
            yield geometry.copy().apply_transform(transform)


def _concatenate(meshes):
    import trimesh

    return trimesh.util.concatenate(meshes)


def _build_model(vertices, faces, uv, visual, source) -> Model:
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
        raise InputError(f"has no vertices (got an array of shape {vertices.shape})", source)
    if faces.ndim != 2 or len(faces) == 0:
        raise InputError("has no faces (a point cloud or an empty mesh cannot be rigged)", source)
    if faces.shape[1] != 3:
        raise InputError(f"faces must be triangles (got shape {faces.shape})", source)
    if faces.min() < 0:
        raise InputError(f"faces refer to a negative vertex index ({int(faces.min())})", source)
    if faces.max() >= len(vertices):
        raise InputError(
            f"faces refer to vertex {int(faces.max())} but there are {len(vertices)} vertices",
            source,
        )
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        first = int(np.argmax(bad))
        shown = ", ".join(repr(float(x)) for x in vertices[first])
        raise InputError(
            f"{int(bad.sum())} of {len(vertices)} vertices have NaN or infinite coordinates "
            f"(the first, number {first + 1} counting from 1: ({shown}))",
            source,
        )
    biggest = float(np.abs(vertices).max())
    if biggest > _FLOAT32_MAX:
        raise InputError(
            f"coordinates reach {biggest:.3g}, beyond the largest 32-bit float "
            f"({_FLOAT32_MAX:.3g}), which is what glTF stores: scale the model down "
            f"(e.g. by 1e-{int(math.floor(math.log10(biggest)))}) before rigging", source)
    lo, hi = used_bounds(np.ascontiguousarray(vertices), np.ascontiguousarray(faces))
    extent = hi - lo
    longest = float(extent.max())
    if longest <= 0 or not np.isfinite(longest):
        raise InputError("all vertices are at one point", source)
    if longest < _SMALLEST_EXTENT:
        raise InputError(
            f"the model is only {longest:.3g} across: the 32-bit floats glTF stores cannot "
            f"hold its shape below {_SMALLEST_EXTENT:g}; scale the model up (e.g. by "
            f"1e{-int(math.floor(math.log10(longest)))}) before rigging", source)
    if extent.min() <= _FLAT * longest:
        axis = "xyz"[int(np.argmin(extent))]
        raise InputError(
            f"the mesh is flat (zero thickness along {axis}): it has no interior to rig",
            source,
        )

    # Uniform scale, longest side 1, centred in the unit cube (paper §3).
    scale = 1.0 / longest
    offset = (lo + hi) / 2.0 - 0.5 / scale
    unit = (vertices - offset) * scale
    _refuse_planar(unit, faces, source)

    # Exact duplicates (seams split by UVs or normals) are one point of the surface.
    quantised = np.round(unit * 2.0**30).astype(np.int64)
    # Merged vertices are numbered by first appearance so the order follows the input.
    first, merged_index = _merge_rows(quantised)
    merged_vertices = unit[first]
    merged_faces = merged_index[faces]
    _refuse_too_few_triangles(merged_faces, source)

    edges = _edge_pairs(merged_faces, len(merged_vertices))
    part = _parts(merged_faces, len(merged_vertices), edges)
    oriented = _orient(merged_vertices, merged_faces, part, edges)
    return Model(
        vertices=read_only(merged_vertices),
        faces=read_only(oriented),
        part=read_only(part),
        input_vertices=read_only(vertices.copy()),
        input_faces=read_only(faces.copy()),
        merged_index=read_only(merged_index.astype(np.int64)),
        scale=float(scale),
        offset=read_only(offset),
        source=source,
        uv=None if uv is None else read_only(uv.copy()),
        visual=visual,
    )


#: The largest finite 32-bit float: glTF stores positions (and joints, matrices) as float32.
_FLOAT32_MAX = float(np.finfo(np.float32).max)
#: The smallest model size whose shape float32 keeps: below this, details of a thousandth of
#: the size fall under float32's smallest normal numbers (1.2e-38) and round away.
_SMALLEST_EXTENT = 1e-30
#: Thickness (as a fraction of the longest side) at or below which a mesh counts as flat.
_FLAT = 1e-9


def _refuse_planar(unit: np.ndarray, faces: np.ndarray, source: str) -> None:
    """Refuse a mesh whose used vertices all lie in one plane (or on one line), whatever its
    orientation: it encloses no volume, and its winding numbers (inflated where faces are
    repeated) would make interior voxels up out of nothing (paper §3.1 needs a solid).

    The thickness is measured along the direction of least spread of the used vertices
    (``unit`` is in the unit cube, so it is a fraction of the longest side).
    """
    used = np.zeros(len(unit), dtype=bool)
    used[faces.ravel()] = True
    points = unit[used]
    centred = points - points.mean(axis=0)
    _, axes = np.linalg.eigh(centred.T @ centred)
    thickness = float(np.ptp(centred @ axes[:, 0]))
    if thickness <= _FLAT:
        raise InputError(
            "the mesh is flat: all its faces lie in one plane, so it encloses no volume to "
            "rig (a single sheet, or one triangle repeated)", source)


def _refuse_too_few_triangles(faces: np.ndarray, source: str) -> None:
    """Refuse a mesh of fewer than 4 distinct proper triangles (after duplicate vertices are
    merged): no closed surface is smaller than a tetrahedron, and repeated copies of a few
    triangles multiply their winding numbers into interior voxels of nothing (paper §3.1
    needs a solid). The first faces settle it for any real mesh; only a mesh whose first 64
    faces hold fewer than 4 distinct triangles is counted in full."""
    def distinct(block):
        proper = block[(block[:, 0] != block[:, 1]) & (block[:, 1] != block[:, 2])
                       & (block[:, 2] != block[:, 0])]
        return len(_merge_rows(np.sort(proper, axis=1))[0]) if len(proper) else 0

    if distinct(faces[:64]) >= 4 or distinct(faces) >= 4:
        return
    count = distinct(faces)
    raise InputError(
        f"has only {count} distinct triangle{'' if count == 1 else 's'} ({len(faces)} faces, "
        "the rest repeat them or have no area): it encloses no volume to rig (a closed "
        "surface needs at least 4)", source)


@numba.njit(cache=True)
def used_bounds(vertices, faces):
    """Lowest and highest corner ``(3,), (3,)`` of the vertices the faces use."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for f in range(faces.shape[0]):
        for corner in range(3):
            v = faces[f, corner]
            for axis in range(3):
                x = vertices[v, axis]
                if x < lo[axis]:
                    lo[axis] = x
                if x > hi[axis]:
                    hi[axis] = x
    return lo, hi


def _edge_pairs(faces: np.ndarray, n_vertices: int):
    """The pairs of faces on the edges (corners 0-1, 1-2, 2-0) that exactly two faces share,
    for :func:`_parts` and :func:`_winding_consistent`.

    Returns
    -------
    first, second : (p,) int64
        The two faces of each such edge (the same face twice for a face that runs along one
        edge both ways), in no particular order.
    consistent : bool
        Whether every such edge is run along in opposite directions by its two faces.
    """
    return _edge_pairs_kernel(np.ascontiguousarray(faces, dtype=np.int64), int(n_vertices))


@numba.njit(cache=True)
def _edge_pairs_kernel(faces, n_vertices):
    """:func:`_edge_pairs`, by bucketing the edges on their lower vertex (a counting sort)
    instead of sorting all edge keys."""
    m = faces.shape[0]
    start = np.zeros(n_vertices + 1, dtype=np.int64)
    for f in range(m):
        for c in range(3):
            p, q = faces[f, c], faces[f, (c + 1) % 3]
            if p != q:
                start[min(p, q) + 1] += 1
    for v in range(n_vertices):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    high = np.empty(start[n_vertices], dtype=np.int64)
    owner = np.empty(start[n_vertices], dtype=np.int64)
    forward = np.empty(start[n_vertices], dtype=np.bool_)
    for f in range(m):
        for c in range(3):
            p, q = faces[f, c], faces[f, (c + 1) % 3]
            if p != q:
                low = min(p, q)
                e = fill[low]
                high[e] = max(p, q)
                owner[e] = f
                forward[e] = p < q
                fill[low] += 1
    first = np.empty(start[n_vertices] // 2 + 1, dtype=np.int64)
    second = np.empty(start[n_vertices] // 2 + 1, dtype=np.int64)
    n_pairs = 0
    consistent = True
    scratch = np.empty(32, dtype=np.int64)
    for v in range(n_vertices):
        lo, hi = start[v], start[v + 1]
        # Group the bucket by the upper vertex (stable, so a pair keeps its face order): an
        # insertion sort for the few edges of a usual vertex, a merge sort for a fan's hub.
        if hi - lo > 32:
            order = stable_order(high[lo:hi]) + lo
        else:
            order = scratch[:hi - lo]
            for e in range(hi - lo):
                x = lo + e
                slot = e
                while slot > 0 and high[order[slot - 1]] > high[x]:
                    order[slot] = order[slot - 1]
                    slot -= 1
                order[slot] = x
        e = 0
        while e < len(order):
            end = e + 1
            while end < len(order) and high[order[end]] == high[order[e]]:
                end += 1
            if end - e == 2:
                a, b = order[e], order[e + 1]
                first[n_pairs] = owner[a]
                second[n_pairs] = owner[b]
                n_pairs += 1
                if forward[a] == forward[b]:
                    consistent = False
            e = end
    return first[:n_pairs], second[:n_pairs], consistent


def _parts(faces: np.ndarray, n_vertices: int, edges=None) -> np.ndarray:
    """Label each face with its connected part, numbered by first face.

    Two faces are in one part when they are the only two faces on an edge (after duplicate
    vertices are merged), as in ``trimesh.Trimesh.split``: closed meshes that only touch at a
    vertex, meet along a non-manifold seam, or overlap without sharing edges (an arm mesh
    pushed into a torso) are separate parts.
    A degenerate face (two corners merged into one) that shares no edge with another face
    joins the part of a face it shares a vertex with, if any.

    Parameters
    ----------
    faces : (m, 3) int64
    n_vertices : int
    edges : tuple, optional
        :func:`_edge_pairs` of ``faces``, if already made.

    Returns
    -------
    (m,) int32
    """
    m = len(faces)
    # Edges shared by exactly two faces join them; a non-manifold edge (three or more faces,
    # e.g. separate meshes glued along a seam) joins nothing, as in trimesh.
    rows, cols, _ = _edge_pairs(faces, n_vertices) if edges is None else edges
    # Faces with no shared edge hang on to a face sharing a vertex with them.
    shares = np.zeros(m, dtype=bool)
    shares[rows] = True
    shares[cols] = True
    degenerate = ((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2])
                  | (faces[:, 2] == faces[:, 0]))
    lonely = np.flatnonzero(~shares & degenerate)
    if len(lonely):
        corner_face = np.full(n_vertices, -1, dtype=np.int64)
        has_edge = np.flatnonzero(shares)
        for k in range(3):
            corner_face[faces[has_edge, k]] = has_edge
        for k in range(3):
            other = corner_face[faces[lonely, k]]
            ok = other >= 0
            rows = np.concatenate([rows, lonely[ok]])
            cols = np.concatenate([cols, other[ok]])
    return link_components(m, np.ascontiguousarray(rows, dtype=np.int64),
                       np.ascontiguousarray(cols, dtype=np.int64))


@numba.njit(cache=True)
def link_components(m, rows, cols):
    """Connected components of ``m`` nodes joined by the links ``rows[i]``-``cols[i]``,
    numbered by their first node (union-find with path halving)."""
    root = np.arange(m)
    for i in range(rows.shape[0]):
        a, b = rows[i], cols[i]
        while root[a] != a:
            root[a] = root[root[a]]
            a = root[a]
        while root[b] != b:
            root[b] = root[root[b]]
            b = root[b]
        if a != b:
            if a < b:
                root[b] = a
            else:
                root[a] = b
    label = np.full(m, -1, dtype=np.int32)
    n = 0
    for f in range(m):
        r = f
        while root[r] != r:
            r = root[r]
        if label[r] < 0:
            label[r] = n
            n += 1
        label[f] = label[r]
    return label


def _orient(vertices: np.ndarray, faces: np.ndarray, part: np.ndarray, edges=None) -> np.ndarray:
    """Make each part's winding consistent and outward, so winding numbers are +1 inside.

    Real meshes come with flipped or inconsistent normals; the interior test (winding numbers)
    needs each closed part oriented outward.
    """
    if not _winding_consistent(faces, len(vertices), edges):
        import trimesh

        mesh = trimesh.Trimesh(vertices, faces.copy(), process=False, validate=False)
        trimesh.repair.fix_winding(mesh)
        faces = np.array(mesh.faces, dtype=np.int64)
    else:
        faces = faces.copy()
    # Signed volume per part, from the divergence theorem; flip parts that enclose negatively.
    a, bc = _corner_and_cross(vertices, faces)
    signed = np.einsum("ij,ij->i", a, bc) / 6.0
    volume = np.bincount(part, weights=signed, minlength=int(part.max()) + 1)
    flip = volume[part] < 0
    faces[flip] = faces[flip][:, ::-1]
    return faces


@numba.njit(cache=True)
def _corner_and_cross(vertices, faces):
    """``a`` and ``b x c`` ``(m, 3)`` of the faces' corners about the cube's centre, exactly as
    ``vertices[faces[:, k]] - 0.5`` and ``np.cross(b, c)`` compute them (each product rounded,
    then the difference), in one pass without the gathers' temporaries."""
    m = faces.shape[0]
    a = np.empty((m, 3))
    bc = np.empty((m, 3))
    for f in range(m):
        i, j, k = faces[f, 0], faces[f, 1], faces[f, 2]
        a[f, 0] = vertices[i, 0] - 0.5
        a[f, 1] = vertices[i, 1] - 0.5
        a[f, 2] = vertices[i, 2] - 0.5
        b0, b1, b2 = vertices[j, 0] - 0.5, vertices[j, 1] - 0.5, vertices[j, 2] - 0.5
        c0, c1, c2 = vertices[k, 0] - 0.5, vertices[k, 1] - 0.5, vertices[k, 2] - 0.5
        p = b1 * c2
        q = b2 * c1
        bc[f, 0] = p - q
        p = b2 * c0
        q = b0 * c2
        bc[f, 1] = p - q
        p = b0 * c1
        q = b1 * c0
        bc[f, 2] = p - q
    return a, bc


def _winding_consistent(faces: np.ndarray, n_vertices: int, edges=None) -> bool:
    """Whether every edge shared by exactly two faces is crossed by them in opposite directions.

    Parameters
    ----------
    faces : (m, 3) int64
    n_vertices : int
    edges : tuple, optional
        :func:`_edge_pairs` of ``faces``, if already made.
    """
    return bool((_edge_pairs(faces, n_vertices) if edges is None else edges)[2])


def _merge_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of ``(n, 3) int64``, numbered by first appearance.

    Returns
    -------
    first : (u,) int64
        Index of the first occurrence of each distinct row, increasing.
    inverse : (n,) int64
        For each row, the number of its distinct row.
    """
    return _merge_rows_kernel(np.ascontiguousarray(rows, dtype=np.int64))


@numba.njit(cache=True)
def _merge_rows_kernel(rows):
    """:func:`_merge_rows` by open-addressing hashing, in one pass in input order."""
    n = rows.shape[0]
    size = 1
    while size < 2 * n:
        size *= 2
    table = np.full(size, -1, dtype=np.int64)  # a row index of each distinct row, or -1
    first = np.empty(n, dtype=np.int64)
    inverse = np.empty(n, dtype=np.int64)
    u = 0
    for i in range(n):
        x, y, z = rows[i, 0], rows[i, 1], rows[i, 2]
        h = (x * np.int64(-7046029254386353131)) ^ (y * np.int64(-4658895280553007687)) \
            ^ (z * np.int64(-8442209824131178207))
        h ^= h >> np.int64(29)
        slot = h & (size - 1)
        while True:
            j = table[slot]
            if j < 0:
                table[slot] = i
                first[u] = i
                inverse[i] = u
                u += 1
                break
            if rows[j, 0] == x and rows[j, 1] == y and rows[j, 2] == z:
                inverse[i] = inverse[j]
                break
            slot = (slot + 1) & (size - 1)
    return first[:u], inverse
