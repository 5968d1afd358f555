"""Whether numba's on-disk cache already holds forcerig's compiled kernels.

Every hot loop is ``numba.njit(cache=True)``: the first run ever compiles them (seconds), later
runs load them from ``__pycache__`` (or ``NUMBA_CACHE_DIR``). The CLI uses this to say it is
compiling once instead of looking stuck.
"""

from __future__ import annotations

import glob
import os

#: The forcerig package folder (this file is in its ``core/``).
PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def numba_modules() -> list[str]:
    """Source files of forcerig that hold cached numba kernels."""
    found = []
    for path in sorted(glob.glob(os.path.join(PACKAGE, "**", "*.py"), recursive=True)):
        with open(path, encoding="utf-8") as handle:
            decorators = [line for line in handle if line.lstrip().startswith("@")]
        if any("cache=True" in line for line in decorators):
            found.append(path)
    return found


def cache_is_warm(skip: tuple[str, ...] = ()) -> bool:
    """True when every module with cached kernels has index files in a numba cache.

    Parameters
    ----------
    skip : tuple of str
        Module stems whose kernels this run will not call (``octree`` when Embree casts the
        rays, ``render`` when no picture is drawn): numba caches a kernel only once it runs.
    """
    # numba writes beside the source unless NUMBA_CACHE_DIR is set; then only there.
    cache_dir = os.environ.get("NUMBA_CACHE_DIR")
    for path in numba_modules():
        stem = os.path.splitext(os.path.basename(path))[0]
        if stem in skip:
            continue
        place = cache_dir or os.path.join(os.path.dirname(path), "__pycache__")
        if not glob.glob(os.path.join(place, "**", f"{stem}.*.nbi"), recursive=True):
            return False
    return True
