"""Default options and option names, in a module that imports nothing heavy.

The command line builds its ``--help`` from these before any numerical module is imported; the
stage modules import them from here so each default is written once.
"""

from __future__ import annotations

#: Default *Voxel-Size* (paper §3.1) as a fraction of the unit cube: 1/64 gives a 64-cell grid
#: along the model's longest side, fine enough for the legs of the shared quadrupeds and the
#: fingers of the shared hand to hold interior voxels, coarse enough for well under a second.
DEFAULT_VOXEL_SIZE = 1.0 / 64.0

WEIGHTINGS = ("rigid", "smooth", "shepard")
DISTANCES = ("euclidean", "volume")
TARGETS = ("joints", "bones")

#: The paper's two bindings (§3.4), by their short names.
ALIASES = {"rigid": "rigid-euclidean-joints", "smooth": "smooth-euclidean-joints"}

#: Every binding name ``bind`` accepts: the paper's short names, then every combination.
BINDINGS = tuple(ALIASES) + tuple(
    f"{w}-{d}-{t}" for w in WEIGHTINGS for d in DISTANCES for t in TARGETS
)

#: The default binding: the one closest to the artists' weights on most of the shared rigged
#: models (median L1 0.44 against 1.22 for the paper's ``smooth``; benchmarks/skinning_report.py).
DEFAULT_BINDING = "shepard-volume-bones"

#: S, the joints per vertex of the smooth and shepard weightings (the paper uses 4; glTF's
#: ``JOINTS_0`` holds 4).
DEFAULT_JOINTS_PER_VERTEX = 4


#: The finest local refinement of the voxel grid where it misses thin parts, as a factor of
#: *Voxel-Size* (forcerig.refine, the paper's multi-resolution future work, §5): 1 turns it
#: off.
DEFAULT_MAX_REFINEMENT = 8
