"""forcerig.core.compiled: the kernels built ahead of time, numba's JIT where they are not, and
the first-run notice (numba's cache judged warm only when every needed module has one)."""

from __future__ import annotations

import os

import numpy as np
import pytest

import forcerig
from forcerig.core import compiled
from forcerig.core.compiled import kernel, kind_of
from forcerig.data import DEMO_MODEL


def test_an_empty_cache_dir_is_cold_and_a_full_one_warm(tmp_path, monkeypatch):
    monkeypatch.setattr(compiled, "ahead_of_time", lambda: False)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert not compiled.cache_is_warm()
    stems = [os.path.splitext(os.path.basename(p))[0] for p in compiled.numba_modules()]
    assert {"voxelize", "thinning", "bone_distance", "bone_heat"} <= set(stems)
    for stem in stems[:-1]:
        (tmp_path / f"{stem}.kernel-1.py311.nbi").write_bytes(b"")
    assert not compiled.cache_is_warm()
    assert compiled.cache_is_warm(skip=(stems[-1],))


def test_kernels_built_ahead_of_time_make_the_cache_warm(monkeypatch, tmp_path):
    monkeypatch.setattr(compiled, "ahead_of_time", lambda: True)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert compiled.cache_is_warm()


def test_kind_of_names_the_types_numba_infers():
    grid = np.zeros((2, 3, 4), dtype=np.uint8)
    assert kind_of(grid) == "uint8[3,C]"
    assert kind_of(np.zeros((3, 2)).T) == "float64[2,F]"
    assert kind_of(np.zeros((4, 4))[:, ::2]) == "float64[2,A]"
    locked = np.zeros(5, dtype=np.int32)
    locked.setflags(write=False)
    assert kind_of(locked) == "int32[1,C,ro]"
    assert kind_of(np.zeros(3, dtype=">f8")) is None  # not native: never built
    assert [kind_of(v) for v in (True, np.bool_(False), 3, 2.5, np.float32(1), np.int64(2))] == [
        "bool", "bool", "int64", "float64", "float32", "int64"]
    assert kind_of(1 << 70) is None and kind_of("text") is None


def _tree(root, files):
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_the_source_stamp_follows_the_installed_sources_only(tmp_path, monkeypatch):
    _tree(tmp_path, {"__init__.py": "", "a.py": "x = 1\n", "sub/__init__.py": "",
                     "sub/b.py": "y = 2\n", "loose/c.py": "z = 3\n", "data/kernels.json": "{}"})
    monkeypatch.setattr(compiled, "PACKAGE", str(tmp_path))
    monkeypatch.setattr(compiled, "SIGNATURES", str(tmp_path / "data" / "kernels.json"))
    stamp = compiled.source_stamp()
    assert len(stamp) == 15 and int(stamp, 16) < 1 << 60
    (tmp_path / "loose" / "c.py").write_text("z = 4\n")  # no __init__.py: not installed
    assert compiled.source_stamp() == stamp
    for name, text in (("sub/b.py", "y = 3\n"), ("data/kernels.json", '{"k": 1}')):
        (tmp_path / name).write_text(text)
        assert compiled.source_stamp() != stamp
        stamp = compiled.source_stamp()


@kernel
def _weighted_sum(values, weight):
    total = 0.0
    for value in values:
        total += weight * value
    return total


def test_a_kernel_not_built_ahead_of_time_runs_on_numba(monkeypatch):
    monkeypatch.setattr(compiled, "recording", {})
    values = np.arange(5.0)
    assert _weighted_sum(values, 2.0) == 20.0 == _weighted_sum.py_func(values, 2.0)
    assert compiled.recording == {_weighted_sum.key: {("float64[1,C]", "float64")}}
    assert _weighted_sum.key == "test_compiled:_weighted_sum"
    assert compiled.REGISTRY[_weighted_sum.key] is _weighted_sum


def test_every_listed_signature_names_a_kernel():
    import importlib

    root = os.path.dirname(compiled.PACKAGE)
    for path in compiled.numba_modules():
        importlib.import_module(os.path.splitext(os.path.relpath(path, root))[0]
                                .replace(os.sep, "."))
    listed = compiled.read_signatures()
    assert listed and set(listed) <= set(compiled.REGISTRY)
    for key, signatures in listed.items():
        n_args = compiled.REGISTRY[key].py_func.__code__.co_argcount
        assert all(len(kinds) == n_args for kinds in signatures), key
    if compiled.ahead_of_time():
        # Every listed signature is built, but those of parallel kernels (which pycc cannot
        # build: they stay with the JIT).
        table = compiled.ahead_of_time_table()
        assert {key: len(v) for key, v in table.items()} == {
            key: 0 if compiled.REGISTRY[key].parallel else len(v)
            for key, v in listed.items()}


@pytest.mark.skipif(not compiled.ahead_of_time(),
                    reason="the kernels are not built ahead of time here")
def test_kernels_built_ahead_of_time_rig_as_numba_jit_does_bit_for_bit(monkeypatch):
    def signature(rig):
        return (rig.skeleton.positions.tobytes(), tuple(rig.skeleton.parents),
                rig.binding.joints.tobytes(), rig.binding.weights.tobytes())

    built = forcerig.rig(DEMO_MODEL)
    monkeypatch.setattr(compiled, "_aot", {})
    for made in compiled.REGISTRY.values():
        monkeypatch.setattr(made, "_built", {})
    assert signature(forcerig.rig(DEMO_MODEL)) == signature(built)
