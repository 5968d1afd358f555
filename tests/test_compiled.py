"""The first-run notice: numba's cache is judged warm only when every needed module has one."""

from __future__ import annotations

import os

from forcerig.core import compiled


def test_an_empty_cache_dir_is_cold_and_a_full_one_warm(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert not compiled.cache_is_warm()
    stems = [os.path.splitext(os.path.basename(p))[0] for p in compiled.numba_modules()]
    assert {"voxelize", "thinning", "bone_distance", "bone_heat"} <= set(stems)
    for stem in stems[:-1]:
        (tmp_path / f"{stem}.kernel-1.py311.nbi").write_bytes(b"")
    assert not compiled.cache_is_warm()
    assert compiled.cache_is_warm(skip=(stems[-1],))
