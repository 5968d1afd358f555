"""Every reader against hostile bytes (issue 22), with hypothesis: any byte string, any
truncation of a good file, and any header lie (a few bytes of a good file changed, or one of
its numbers) is either read or refused with forcerig's one-line error (a ForcerigError),
never another exception, within a time and memory bound.

The readers are those of :data:`READERS`, each given a file name and the path it is to read.
A new reader joins by adding an entry, and is then fuzzed as the others are; the motion
readers (BVH, and glTF animations read as clips) are among them.
"""

from __future__ import annotations

import base64
import json
import os
import struct
import tempfile
import time
import tracemalloc
import warnings

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

import forcerig  # noqa: E402
from bad_inputs import CUBE_FACES, CUBE_VERTICES, _gltf_document, cube_glb, cube_obj_text  # noqa: E402,E501
from forcerig.core.errors import ForcerigError  # noqa: E402

#: The longest one read may take (s), and the most memory it may allocate (bytes, as
#: tracemalloc counts Python's and numpy's allocations): a file of a few kB must never cost
#: more, whatever it claims to hold.
TIME_BOUND, MEMORY_BOUND = 5.0, 256 * 2**20


def _ply_ascii() -> bytes:
    lines = ["ply", "format ascii 1.0", "element vertex 8", "property float x",
             "property float y", "property float z", "element face 12",
             "property list uchar int vertex_indices", "end_header"]
    lines += [f"{x} {y} {z}" for x, y, z in CUBE_VERTICES]
    lines += [f"3 {a} {b} {c}" for a, b, c in CUBE_FACES]
    return ("\n".join(lines) + "\n").encode()


def _ply_binary() -> bytes:
    header = ("ply\nformat binary_little_endian 1.0\nelement vertex 8\nproperty float x\n"
              "property float y\nproperty float z\nelement face 12\n"
              "property list uchar int vertex_indices\nend_header\n").encode()
    body = np.asarray(CUBE_VERTICES, "<f4").tobytes()
    body += b"".join(struct.pack("<B3i", 3, *face) for face in CUBE_FACES)
    return header + body


def _stl() -> bytes:
    v = np.asarray(CUBE_VERTICES, np.float32)
    body = b"".join(struct.pack("<12fH", 0, 0, 0, *v[a], *v[b], *v[c], 0)
                    for a, b, c in CUBE_FACES)
    return b"\0" * 80 + struct.pack("<I", len(CUBE_FACES)) + body


def _off() -> bytes:
    lines = ["OFF", "8 12 0"] + [f"{x} {y} {z}" for x, y, z in CUBE_VERTICES]
    lines += [f"3 {a} {b} {c}" for a, b, c in CUBE_FACES]
    return ("\n".join(lines) + "\n").encode()


def _gltf() -> bytes:
    document, blob = _gltf_document(None, CUBE_VERTICES, CUBE_FACES)
    document["buffers"][0]["uri"] = ("data:application/octet-stream;base64,"
                                     + base64.b64encode(blob).decode())
    return json.dumps(document).encode()


def _written(write) -> bytes:
    """The bytes a forcerig writer gives (seeds as forcerig itself writes them)."""
    with tempfile.TemporaryDirectory() as folder:
        path = write(folder)
        with open(path, "rb") as handle:
            return handle.read()


def _cube_rig():
    from forcerig.io.model import load

    model = load((np.asarray(CUBE_VERTICES, float), np.asarray(CUBE_FACES)))
    skeleton = forcerig.Skeleton(positions=np.array([[0.5, 0.2, 0.5], [0.5, 0.8, 0.5]]),
                                 parents=np.array([-1, 0]), names=("root", "tip"),
                                 surface_distance=np.full(2, 0.2), force=np.ones(2),
                                 edges=np.array([[0, 1]]))
    n = len(model.input_vertices)
    binding = forcerig.Binding(joints=np.tile([0, 1], (n, 1)),
                               weights=np.full((n, 2), 0.5), method="rigid")
    return forcerig.Rig(model=model, skeleton=skeleton, binding=binding)


def _seed(name: str) -> bytes:
    from forcerig.export import write_glb, write_rignet, write_skeleton_json

    rig = _cube_rig()

    def write(folder):
        path = os.path.join(folder, name)
        {"json": lambda: write_skeleton_json(rig.skeleton, path),
         "txt": lambda: write_rignet(rig, path),
         "glb": lambda: write_glb(rig, path)}[name.rsplit(".", 1)[-1]]()
        return path
    return _written(write)


def _npz() -> bytes:
    import io

    handle = io.BytesIO()
    np.savez(handle, weights=np.full((8, 2), 0.5))
    return handle.getvalue()


def _read_mesh(path):
    return forcerig.load(path)


def _read_skeleton(path):
    return forcerig.export.read_skeleton_json(path)


def _read_rignet(path):
    return forcerig.export.read_rignet(path)


def _read_rig(path):
    return forcerig.export.read_glb(path)


def _read_reference_weights(path):
    """The dataset reference (``NAME.bind.obj``, ``NAME.joints.json``, ``NAME.skin.npz``)
    with the fuzzed bytes as its weights."""
    from forcerig.io.reference import read_reference

    folder = os.path.dirname(path)
    with open(os.path.join(folder, "m.bind.obj"), "w") as handle:
        handle.write(cube_obj_text())
    with open(os.path.join(folder, "m.joints.json"), "w") as handle:
        json.dump({"names": ["root", "tip"], "positions": [[0.5, 0.2, 0.5], [0.5, 0.8, 0.5]],
                   "parents": [-1, 0], "deforming": [True, True]}, handle)
    os.replace(path, os.path.join(folder, "m.skin.npz"))
    return read_reference(folder, "m")


def _bvh() -> bytes:
    """The test BVH clip cut to its first three frames (the reader checks the frame count)."""
    with open(os.path.join(os.path.dirname(__file__), "data", "cmu_like_walk.bvh")) as handle:
        lines = handle.read().splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("Frames:"))
    lines[start] = "Frames: 3"
    return ("\n".join(lines[:start + 2 + 3]) + "\n").encode()


def _clip_glb() -> bytes:
    """The shipped idle clip (a skeleton and its animation)."""
    from forcerig.motion.library import LIBRARY

    with open(os.path.join(LIBRARY, "kaykit_idle.glb"), "rb") as handle:
        return handle.read()


def _read_bvh(path):
    from forcerig.motion.bvh import read_bvh

    return read_bvh(path)


def _read_clip(path):
    from forcerig.motion.gltf_clip import read_gltf_clip

    return read_gltf_clip(path)


#: suffix -> (seed bytes, reader of a path).
READERS = {
    "bvh": (_bvh(), _read_bvh),
    "clip.glb": (_clip_glb(), _read_clip),
    "obj": (cube_obj_text().encode(), _read_mesh),
    "ply": (_ply_ascii(), _read_mesh),
    "bply.ply": (_ply_binary(), _read_mesh),
    "stl": (_stl(), _read_mesh),
    "off": (_off(), _read_mesh),
    "glb": (cube_glb(), _read_mesh),
    "gltf": (_gltf(), _read_mesh),
    "rig.glb": (_seed("rig.glb"), _read_rig),
    "json": (_seed("skeleton.json"), _read_skeleton),
    "txt": (_seed("rig.txt"), _read_rignet),
    "skin.npz": (_npz(), _read_reference_weights),
}
try:  # compressed glTF, where the decoders (the test extra) are installed
    from compressed_gltf import draco_glb, meshopt_glb

    READERS["draco.glb"] = (draco_glb(CUBE_VERTICES, CUBE_FACES), _read_mesh)
    READERS["meshopt.glb"] = (meshopt_glb(CUBE_VERTICES, CUBE_FACES), _read_mesh)
except ImportError:
    pass


def _read(kind: str, data: bytes):
    """Read ``data`` as a file of ``kind``: what is read, or the ForcerigError; asserts the
    bounds and that nothing else escapes."""
    _, reader = READERS[kind]
    suffix = kind.rsplit(".", 1)[-1]
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "fuzzed." + suffix)
        with open(path, "wb") as handle:
            handle.write(data)
        tracemalloc.start()
        start = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # forcerig's warnings: not what is tested
                outcome = reader(path)
        except ForcerigError as exc:
            outcome = exc
            message = str(exc)
            assert "\n" not in message and message, repr(message)
        finally:
            elapsed = time.perf_counter() - start
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
    assert elapsed < TIME_BOUND, f"{kind}: {elapsed:.1f} s for {len(data)} bytes"
    assert peak < MEMORY_BOUND, f"{kind}: {peak / 2**20:.0f} MiB for {len(data)} bytes"
    return outcome


def test_every_seed_reads():
    """The seeds are good files: the fuzzing starts from what the readers accept."""
    for kind in READERS:
        assert not isinstance(_read(kind, READERS[kind][0]), ForcerigError), kind


_SETTINGS = settings(max_examples=80, deadline=None, derandomize=True, database=None,
                     suppress_health_check=[HealthCheck.too_slow])
_KINDS = st.sampled_from(sorted(READERS))


@_SETTINGS
@given(kind=_KINDS, data=st.binary(max_size=600))
def test_any_bytes(kind, data):
    _read(kind, data)


@_SETTINGS
@given(kind=_KINDS, cut=st.floats(0, 1))
def test_any_truncation(kind, cut):
    seed = READERS[kind][0]
    _read(kind, seed[:int(len(seed) * cut)])


@_SETTINGS
@given(kind=_KINDS, edits=st.lists(st.tuples(st.floats(0, 1), st.integers(0, 255)),
                                   min_size=1, max_size=4))
def test_any_bytes_changed(kind, edits):
    data = bytearray(READERS[kind][0])
    for where, value in edits:
        data[min(int(where * len(data)), len(data) - 1)] = value
    _read(kind, bytes(data))


_LIES = st.sampled_from(["0", "-1", "1", "7", "13", "255", "65535", "4294967295",
                         "99999999999", "1e308", "nan", "-0", "3.5"])


@_SETTINGS
@given(kind=_KINDS, which=st.integers(0, 40), lie=_LIES)
def test_any_number_a_lie(kind, which, lie):
    """One number of the file (a count in a header, an index, a byteLength) replaced."""
    import re

    seed = READERS[kind][0]
    numbers = list(re.finditer(rb"\d+", seed))
    if not numbers:
        return
    found = numbers[which % len(numbers)]
    _read(kind, seed[:found.start()] + lie.encode() + seed[found.end():])


@_SETTINGS
@given(count=st.sampled_from([0, 1, 13, 2**31 - 1, 2**32 - 1]),
       at=st.sampled_from([80, 84 + 10, 84 + 49]))
def test_binary_headers_that_lie(count, at):
    """The binary counts (the STL triangle count; GLB lengths) set to what they are not."""
    stl = bytearray(_stl())
    stl[80:84] = struct.pack("<I", count)
    _read("stl", bytes(stl))
    glb = bytearray(cube_glb())
    glb[8:12] = struct.pack("<I", count)
    _read("glb", bytes(glb))
    glb = bytearray(cube_glb())
    glb[12:16] = struct.pack("<I", count)
    _read("glb", bytes(glb))
