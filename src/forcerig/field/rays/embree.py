"""The ``embree`` ray backend: Intel Embree 4, the library that embreex ships.

The scene is built through Embree's C API directly (``ctypes``) and queried by numba kernels
that call ``rtcIntersect1`` once per ray and write the answer straight into the caller's
array, with the GIL released, over small chunks handed to a thread pool: no result arrays to
allocate, convert and concatenate per call (as ``embreex``'s ``scene.run`` needs), and a core
slowed by other work does not hold the rest up at the end. The scene is the one embreex
builds (a static triangle mesh in a robust scene, the same vertex and index buffers,
``tnear = 0``, ``tfar = 1e37``), so the answers are bit for bit embreex's
(``tests/test_embree_scene.py`` checks it). Where Embree's library cannot be found next to
embreex, embreex's calls are used instead.
"""

from __future__ import annotations

import ctypes
import glob
import os
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ...core.errors import MissingDependencyError

#: Rays per task of the thread pool: small enough that a busy core does not hold the others
#: up at the end of a call, large enough that Python's share (a few microseconds) is nothing.
CHUNK = 1 << 15

#: Scenes of at least this many triangles trace the rays of a chunk grouped by direction
#: (:func:`_by_direction`). Measured in rays per CPU-second of the force field's rays: 22%
#: more on igea (268k triangles), 1.5% fewer on armadillo (86k), 3.5% fewer on homer (12k).
GROUP_FACES = 1 << 17

#: Embree reports a miss as this distance.
_MISS = 1e30

# Embree 4 constants (rtcore_common.h, rtcore_geometry.h, rtcore_scene.h).
_GEOMETRY_TYPE_TRIANGLE = 0
_BUFFER_TYPE_INDEX = 0
_BUFFER_TYPE_VERTEX = 1
_FORMAT_UINT3 = 0x5003
_FORMAT_FLOAT3 = 0x9003
_SCENE_FLAG_ROBUST = 1 << 2  # embreex's EmbreeScene() is robust by default


def _embree_library():
    """Embree's shared library as loaded by embreex (ctypes handle), or None."""
    try:
        import embreex
        from embreex import rtcore_scene  # noqa: F401  (loads libembree4 into the process)
    except ImportError:
        return None
    root = os.path.dirname(os.path.dirname(os.path.abspath(embreex.__file__)))
    candidates = sorted(glob.glob(os.path.join(root, "embreex.libs", "libembree4*")))
    if not candidates:  # a build linked against a system Embree: find the one loaded
        try:
            with open("/proc/self/maps", encoding="utf-8") as maps:
                candidates = sorted({line.split()[-1] for line in maps
                                     if "libembree4" in line and "/" in line})
        except OSError:
            candidates = []
    for path in candidates:
        try:
            lib = ctypes.CDLL(path)
            lib.rtcIntersect1  # noqa: B018  (raises AttributeError if it is not Embree 4)
        except (OSError, AttributeError):
            continue
        vp = ctypes.c_void_p
        lib.rtcNewDevice.restype = vp
        lib.rtcNewDevice.argtypes = [ctypes.c_char_p]
        lib.rtcReleaseDevice.argtypes = [vp]
        lib.rtcGetDeviceError.restype = ctypes.c_int
        lib.rtcGetDeviceError.argtypes = [vp]
        lib.rtcNewScene.restype = vp
        lib.rtcNewScene.argtypes = [vp]
        lib.rtcSetSceneFlags.argtypes = [vp, ctypes.c_int]
        lib.rtcCommitScene.argtypes = [vp]
        lib.rtcReleaseScene.argtypes = [vp]
        lib.rtcNewGeometry.restype = vp
        lib.rtcNewGeometry.argtypes = [vp, ctypes.c_int]
        lib.rtcSetNewGeometryBuffer.restype = vp
        lib.rtcSetNewGeometryBuffer.argtypes = [vp, ctypes.c_int, ctypes.c_uint, ctypes.c_int,
                                                ctypes.c_size_t, ctypes.c_size_t]
        lib.rtcCommitGeometry.argtypes = [vp]
        lib.rtcAttachGeometry.restype = ctypes.c_uint
        lib.rtcAttachGeometry.argtypes = [vp, vp]
        lib.rtcReleaseGeometry.argtypes = [vp]
        return lib
    return None


_LIBRARY: list = []


def _library():
    if not _LIBRARY:
        _LIBRARY.append(_embree_library())
    return _LIBRARY[0]


class EmbreeScene:
    """First-hit queries against a triangle mesh with Embree (released GIL, threaded)."""

    backend = "embree"

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        try:
            import embreex  # noqa: F401
        except ImportError:  # pragma: no cover - depends on the install
            raise MissingDependencyError(
                "the 'embree' ray backend needs the embreex package: pip install embreex"
            ) from None
        from ...core.defaults import ray_threads

        self._threads = ray_threads()
        vertices = np.ascontiguousarray(vertices, dtype=np.float32)
        faces = np.ascontiguousarray(faces, dtype=np.int32)
        self._lib = _library()
        self._device = self._handle = None
        if self._lib is not None:
            self._build(vertices, faces)
        else:  # pragma: no cover - embreex without a findable libembree4
            from embreex import rtcore_scene
            from embreex.mesh_construction import TriangleMesh

            self._scene = rtcore_scene.EmbreeScene()
            self._mesh = TriangleMesh(self._scene, vertices, faces)
            # Embree commits the scene lazily on the first query; do it before threads share it.
            one = np.zeros((1, 3), dtype=np.float32)
            self._scene.run(one, one + np.float32(1.0), query="DISTANCE")

    def _build(self, vertices, faces):
        lib = self._lib
        self._device = lib.rtcNewDevice(None)
        if not self._device:
            raise MissingDependencyError("Embree could not create a device")
        self._handle = lib.rtcNewScene(self._device)
        lib.rtcSetSceneFlags(self._handle, _SCENE_FLAG_ROBUST)
        geometry = lib.rtcNewGeometry(self._device, _GEOMETRY_TYPE_TRIANGLE)
        # Vertices padded to 16 bytes, as embreex lays them out (Embree reads 16 at a time).
        buffer = lib.rtcSetNewGeometryBuffer(geometry, _BUFFER_TYPE_VERTEX, 0, _FORMAT_FLOAT3,
                                             16, max(1, len(vertices)))
        target = np.ctypeslib.as_array(ctypes.cast(buffer, ctypes.POINTER(ctypes.c_float)),
                                       shape=(max(1, len(vertices)), 4))
        target[:] = 0.0
        target[:len(vertices), :3] = vertices
        buffer = lib.rtcSetNewGeometryBuffer(geometry, _BUFFER_TYPE_INDEX, 0, _FORMAT_UINT3,
                                             12, len(faces))
        if len(faces):
            np.ctypeslib.as_array(ctypes.cast(buffer, ctypes.POINTER(ctypes.c_int32)),
                                  shape=(len(faces), 3))[:] = faces
        lib.rtcCommitGeometry(geometry)
        lib.rtcAttachGeometry(self._handle, geometry)
        lib.rtcReleaseGeometry(geometry)
        lib.rtcCommitScene(self._handle)
        error = lib.rtcGetDeviceError(self._device)
        if error:
            raise RuntimeError(f"Embree failed to build the scene (error {error})")
        self._intersect1 = ctypes.cast(lib.rtcIntersect1, ctypes.c_void_p).value
        self._grouped = len(faces) >= GROUP_FACES

    def __del__(self):
        lib = getattr(self, "_lib", None)
        if lib is not None and getattr(self, "_handle", None):
            lib.rtcReleaseScene(self._handle)
            lib.rtcReleaseDevice(self._device)
            self._handle = self._device = None

    def _order(self, directions, start, stop):
        """Rays ``start..stop-1`` in the order to trace them: grouped by direction on large
        scenes (:func:`_by_direction`), else as given. Chosen here rather than in the tracing
        kernels, so that a first run on a small scene does not compile the grouping."""
        if self._grouped:
            return _by_direction(directions, start, stop)
        return np.arange(start, stop)

    def _parallel(self, n, work):
        """Run ``work(start, stop)`` over ``[0, n)`` in chunks, on every core."""
        starts = range(0, n, CHUNK)
        if n <= CHUNK or self._threads == 1:
            for s in starts:
                work(s, min(n, s + CHUNK))
            return
        with ThreadPoolExecutor(self._threads) as pool:
            list(pool.map(lambda s: work(s, min(n, s + CHUNK)), starts))

    def distances(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Distance along each unit ray to its first hit, ``inf`` on a miss; ``(k,) float32``."""
        o = np.ascontiguousarray(origins, dtype=np.float32)
        d = np.ascontiguousarray(directions, dtype=np.float32)
        n = len(o)
        out = np.empty(n, dtype=np.float32)
        if self._handle is None:  # pragma: no cover - embreex fallback
            def work(s, e):
                t = self._scene.run(o[s:e], d[s:e], query="DISTANCE")
                out[s:e] = np.where(t > _MISS, np.float32(np.inf), t)
        else:
            fn, scene = self._intersect1, self._handle

            def work(s, e):
                trace_distances(fn, scene, o, d, self._order(d, s, e), out)
        self._parallel(n, work)
        return out

    def first_hit(self, origins: np.ndarray, directions: np.ndarray):
        """Distances ``(k,) float64`` (``inf`` on a miss) and hit faces ``(k,) int64`` (-1)."""
        o = np.ascontiguousarray(origins, dtype=np.float32)
        d = np.ascontiguousarray(directions, dtype=np.float32)
        n = len(o)
        out_t = np.empty(n, dtype=np.float64)
        out_f = np.empty(n, dtype=np.int64)
        if self._handle is None:  # pragma: no cover - embreex fallback
            def work(s, e):
                r = self._scene.run(o[s:e], d[s:e], query="INTERSECT", output=1)
                t = np.asarray(r["tfar"], dtype=np.float64)
                f = np.asarray(r["primID"], dtype=np.int64)
                miss = (f < 0) | (t > _MISS)
                t[miss] = np.inf
                f[miss] = -1
                out_t[s:e] = t
                out_f[s:e] = f
        else:
            fn, scene = self._intersect1, self._handle

            def work(s, e):
                trace_first_hit(fn, scene, o, d, self._order(d, s, e), out_t, out_f)
        self._parallel(n, work)
        return out_t, out_f


# --- the kernels: one rtcIntersect1 per ray, called from numba through its address ----------

@intrinsic
def _call_intersect1(typingctx, function, scene, rayhit):
    """``rtcIntersect1(scene, rayhit, NULL)`` with the function, scene and ray given as
    addresses (integers), so that the compiled kernel holds no address and caches."""
    signature = types.void(types.intp, types.intp, types.intp)

    def codegen(context, builder, sig, args):
        pointer = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [pointer, pointer, pointer])
        callee = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(callee, [builder.inttoptr(args[1], pointer),
                              builder.inttoptr(args[2], pointer), ir.Constant(pointer, None)])
        return context.get_dummy_value()

    return signature, codegen


# RTCRayHit (rtcore_ray.h), in 4-byte words: org 0-2, tnear 3, dir 4-6, time 7, tfar 8,
# mask 9, id 10, flags 11, Ng 12-14, u 15, v 16, primID 17, geomID 18, instID 19 (and
# instPrimID 20 in builds with instance arrays); 16-byte aligned, 80 or 96 bytes.
_WORDS = 32
_INVALID = 0xFFFFFFFF


@numba.njit(cache=True, nogil=True)
def _ray_buffer():
    raw = np.zeros(_WORDS + 16, dtype=np.float32)
    skip = ((64 - raw.ctypes.data % 64) % 64) // 4
    return raw[skip:skip + _WORDS]


@numba.njit(cache=True, nogil=True)
def _trace(function, scene, ray, words, origins, directions, i):
    ray[0] = origins[i, 0]
    ray[1] = origins[i, 1]
    ray[2] = origins[i, 2]
    ray[3] = 0.0
    ray[4] = directions[i, 0]
    ray[5] = directions[i, 1]
    ray[6] = directions[i, 2]
    ray[7] = 0.0
    ray[8] = np.float32(1e37)
    words[9] = _INVALID
    words[10] = 0
    words[11] = 0
    words[17] = _INVALID
    words[18] = _INVALID
    words[19] = _INVALID
    words[20] = _INVALID
    _call_intersect1(function, scene, ray.ctypes.data)


#: Direction cells per axis of the cube [-1, 1]^3 that rays are grouped by (8^3 cells).
_CELLS = 8


@numba.njit(cache=True, nogil=True)
def _by_direction(directions, start, stop):
    """Rays ``start..stop-1`` grouped by the cell of their direction (a stable counting sort).

    Rays with about the same direction from nearby origins (the force field's rays of one
    direction from neighbouring voxels) then run one after another and walk the same nodes
    of Embree's tree, which stay in the caches: on a 268k-triangle mesh, whose tree does
    not fit them, that is about 20% more rays a CPU-second. Each ray's answer is the same in
    any order. Below :data:`GROUP_FACES` triangles the sort costs more than it saves.
    """
    m = stop - start
    cell = np.empty(m, dtype=np.int32)
    counts = np.zeros(_CELLS ** 3 + 1, dtype=np.int64)
    for j in range(m):
        key = 0
        for axis in range(3):
            q = int((directions[start + j, axis] + 1.0) * (_CELLS / 2.0))
            key = key * _CELLS + min(max(q, 0), _CELLS - 1)
        cell[j] = key
        counts[key + 1] += 1
    for c in range(_CELLS ** 3):
        counts[c + 1] += counts[c]
    order = np.empty(m, dtype=np.int64)
    for j in range(m):
        order[counts[cell[j]]] = start + j
        counts[cell[j]] += 1
    return order


@numba.njit(cache=True, nogil=True)
def trace_distances(function, scene, origins, directions, order, out):
    """``out[i]`` = distance to the first hit of ray ``i`` (``inf`` on a miss), for the rays
    ``order`` in that order."""
    ray = _ray_buffer()
    words = ray.view(np.uint32)
    for i in order:
        _trace(function, scene, ray, words, origins, directions, i)
        t = ray[8]
        out[i] = np.float32(np.inf) if t > _MISS else t


@numba.njit(cache=True, nogil=True)
def trace_first_hit(function, scene, origins, directions, order, out_t, out_face):
    """Distance (float64, ``inf`` on a miss) and face (-1 on a miss) of the first hit of each
    ray of ``order``."""
    ray = _ray_buffer()
    words = ray.view(np.uint32)
    for i in order:
        _trace(function, scene, ray, words, origins, directions, i)
        t = ray[8]
        face = words[17]
        if face == _INVALID or t > _MISS:
            out_t[i] = np.inf
            out_face[i] = -1
        else:
            out_t[i] = t
            out_face[i] = face
