"""The plain-OBJ reader (``v``/``f`` lines only) gives what trimesh gives, and declines the rest."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from forcerig.io.model import load
from forcerig.io.objtext import _read_plain_obj

PLAIN = """# a tetrahedron
v 0 0 0
v 1.0 0 0
v 0 1e0 0.0

v 0.1234567890123456789 0.3 1
f 1 3 2
f 1 2 4
f 2 3 4
f 3 1 4
"""


def write(tmp_path, text, name="m.obj", newline="\n"):
    path = tmp_path / name
    path.write_bytes(text.replace("\n", newline).encode())
    return str(path)


@pytest.fixture(params=["np.fromstring", "kernels"])
def coordinate_reader(request, monkeypatch):
    """Small files' coordinates go to np.fromstring, large ones' to the kernels: test both."""
    if request.param == "kernels":
        monkeypatch.setattr("forcerig.io.objtext._KERNEL_COORDINATES_MIN_BYTES", 0)
    return request.param


@pytest.mark.parametrize("text", [PLAIN, PLAIN.rstrip("\n"), PLAIN.replace("\n\n", "\n\n\n")])
@pytest.mark.parametrize("newline", ["\n", "\r\n"])
def test_plain_matches_trimesh(tmp_path, newline, text, coordinate_reader):
    path = write(tmp_path, text, newline=newline)
    got = _read_plain_obj(path)
    assert got is not None
    mesh = trimesh.load(path, process=False, maintain_order=True)
    assert np.array_equal(got[0], mesh.vertices) and got[0].dtype == np.float64
    assert np.array_equal(got[1], mesh.faces) and got[1].dtype == np.int64


@pytest.mark.parametrize("text", [
    PLAIN.replace("f 3 1 4", "f 3 1 4 2"),                 # a quad
    PLAIN.replace("f 1 3 2", "f 1/1 3/3 2/2"),             # corner attributes
    PLAIN.replace("f 1 3 2", "f -4 -2 -3"),                # relative indices
    PLAIN.replace("v 0 0 0", "v 0 0 0 1 0 0"),             # vertex colours
    PLAIN.replace("v 0 0 0", "  v 0 0 0"),                 # leading blanks
    PLAIN + "vt 0 0\n",                                     # texture coordinates
    PLAIN + "v 5 5 5\n",                                    # a vertex after the faces
    "mtllib m.mtl\n" + PLAIN,
    PLAIN.replace("f 1 3 2", "f 1 3 9"),                   # index out of range
    PLAIN.replace("v 1.0 0 0", "v 1.0 0 x"),
    PLAIN.replace("v 1.0 0 0", "v 1.0 0"),                 # a vertex of two coordinates
    PLAIN.replace("\n\n", "\n   \n"),                   # a line of blanks
    PLAIN.replace("v 0 0 0", "vn 0 0 1\nv 0 0 0"),        # a two-letter marker
    PLAIN.replace("f 1 2 4", "g part\nf 1 2 4"),           # a group
    PLAIN.replace("v 0 0 0", "v0 0 0 0"),                  # a marker run into its number
])
def test_anything_else_is_left_to_trimesh(tmp_path, text, coordinate_reader):
    assert _read_plain_obj(write(tmp_path, text)) is None


def test_load_is_the_same_either_way(tmp_path, monkeypatch):
    path = write(tmp_path, PLAIN)
    fast = load(path)
    monkeypatch.setattr("forcerig.io.model.plain_obj_arrays", lambda data: None)
    slow = load(path)
    for name in ("vertices", "faces", "part", "input_vertices", "input_faces"):
        if hasattr(fast, name):
            assert np.array_equal(getattr(fast, name), getattr(slow, name)), name



def test_face_indices_read_as_fromstring_reads_them():
    from forcerig.io.objtext import _parse_indices

    rng = np.random.default_rng(0)
    numbers = [str(x) for x in rng.integers(0, 10**12, 3000)] + ["0007", "0" * 25 + "12"]
    text = "".join(f"f {' '.join(numbers[i:i + 3])}\r\n" for i in range(0, len(numbers) - 2, 3))
    reference = np.fromstring(text.replace("f", " "), dtype=np.int64, sep=" ")
    got = _parse_indices(np.frombuffer(text.encode(), dtype=np.uint8), len(reference))
    np.testing.assert_array_equal(got, reference)
    # Too many or too few indices, or one too large for int64: nothing.
    raw = np.frombuffer(text.encode(), dtype=np.uint8)
    assert len(_parse_indices(raw, len(reference) + 1)) == 0
    assert len(_parse_indices(raw, len(reference) - 1)) == 0
    assert len(_parse_indices(np.frombuffer(b"f 1 2 99999999999999999999", np.uint8), 3)) == 0


def _bits(values):
    return np.asarray(values, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("style", ["%.6f", "%.9g", "%.15g", "%.16g", "%.17g", "%.18g", "%.17e",
                                   "repr"])
def test_coordinates_read_as_strtod_reads_them(style):
    from forcerig.io.objtext import _parse_coordinates

    rng = np.random.default_rng(0)
    values = rng.normal(size=20000) * 10.0 ** rng.integers(-8, 5, 20000)
    values[:5000] = np.round(values[:5000], 6)  # the doubles of short decimals, as repr prints
    tokens = [repr(float(v)) if style == "repr" else style % v for v in values]
    text = "".join(f"v {' '.join(tokens[i:i + 3])}\n" for i in range(0, len(tokens) - 2, 3))
    count = 3 * (len(tokens) // 3)
    got = _parse_coordinates(text.encode(), count)
    reference = [float(t) for t in tokens[:count]]  # Python's float() is correctly rounded
    if got is not None:
        np.testing.assert_array_equal(_bits(got), _bits(reference))
    for token, value in zip(tokens[:300], reference):  # each on its own, fast or not
        one = _parse_coordinates(token.encode(), 1)
        if one is not None:
            assert _bits(one)[0] == _bits([value])[0], token
    if style in ("%.6f", "%.9g", "%.15g", "%.16g", "%.17g", "repr"):
        assert got is not None  # these stay on the kernels' paths: none has 19 digits


@pytest.mark.parametrize("token", [
    "4503599627370496.5", "4503599627370497.5",            # exact ties: to the even neighbour
    "2251799813685248.25", "2251799813685248.75", "4503599627370495.75",  # ... below 2**52
    "-4503599627370496.5", "-0", "-0.0", "0", ".5", "1.", "+2", "1e5", "1E-5",
    "9.9999999999999995e-07", "5.0000000000000004e-06", "0.99999999999999999",
    "2.2250738585072014e-12", "123456789012345678e-30", "1e-30",
])
def test_hard_coordinates_are_correctly_rounded(token):
    from forcerig.io.objtext import _parse_coordinates

    got = _parse_coordinates(token.encode(), 1)
    assert got is not None
    assert _bits(got)[0] == _bits([float(token)])[0]


@pytest.mark.parametrize("token", ["nan", "inf", "-", "1e", "1.5.2", "1e-31", "1e23",
                                   "12345678901234567890", "0.1234567890123456789",
                                   "12345678901234567"])
def test_coordinates_off_the_fast_path_are_declined(token):
    from forcerig.io.objtext import _parse_coordinates

    assert _parse_coordinates(token.encode(), 1) is None
    assert _parse_coordinates(b"1 2", 1) is None and _parse_coordinates(b"1", 2) is None


def test_long_coordinates_fall_back_to_the_same_arrays(tmp_path, coordinate_reader):
    text = PLAIN.replace("v 0 1e0 0.0", "v 0 1e0 1e-40")  # beyond the kernels: fromstring
    path = write(tmp_path, text)
    got = _read_plain_obj(path)
    mesh = trimesh.load(path, process=False, maintain_order=True)
    assert got is not None and np.array_equal(got[0], mesh.vertices)
