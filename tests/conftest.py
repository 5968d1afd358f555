"""Suite-wide set-up: with parallel workers (``make test`` runs pytest-xdist's ``-n 2``), numba's
kernels are compiled once, by the controlling process, before the workers start."""

from __future__ import annotations

import warnings


def pytest_configure(config):
    # Two workers that both find numba's cache cold (a clean clone) would compile the same
    # kernels at once: twice the work, and two writers of one kernel's cache index. Compiling
    # them here first, in one process, leaves the workers a warm cache to load from. A run
    # without workers compiles as it goes, as before.
    if getattr(config, "workerinput", None) is not None:
        return  # a worker: the controller has done it
    if not getattr(config.option, "numprocesses", None):
        return
    from forcerig.core import compiled

    if compiled.cache_is_warm():
        return
    import trimesh

    import forcerig
    from forcerig.data import DEMO_MODEL

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        forcerig.rig(DEMO_MODEL)
        forcerig.force_field(trimesh.creation.box(), voxel_size=1 / 16, backend="octree")
