"""Default options and option names, in a module that imports nothing heavy.

The command line builds its ``--help`` from these before any numerical module is imported; the
stage modules import them from here so each default is written once.
"""

from __future__ import annotations

#: Default *Voxel-Size* (paper §3.1) as a fraction of the unit cube: 1/64 gives a 64-cell grid
#: along the model's longest side, fine enough for the legs of the shared quadrupeds and the
#: fingers of the shared hand to hold interior voxels, coarse enough for well under a second.
DEFAULT_VOXEL_SIZE = 1.0 / 64.0

#: The default memory budget of a run, in bytes (2 GiB): a voxel size whose estimated peak
#: (forcerig.core.memory.estimate_memory) exceeds it is refused before the work; raise it with
#: ``memory_limit`` / ``--memory-limit``.
DEFAULT_MEMORY_LIMIT = 2 * 2**30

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
#: models; with its weights diffused along the surface (``forcerig.binding.skinning.DEFAULT_DIFFUSION``),
#: median L1 0.500 over the 62 artist-rigged models, cross-validated, against 1.244 for the
#: paper's ``smooth`` (benchmarks/skin_crossval.py).
DEFAULT_BINDING = "shepard-volume-bones"

#: The paper's binding (§3.4): smooth weights from straight-line distances to the S nearest
#: joints, ``--method paper``'s and the baseline of the skinning metrics.
PAPER_BINDING = "smooth"

#: S, the joints per vertex of the smooth and shepard weightings (the paper uses 4; glTF's
#: ``JOINTS_0`` holds 4).
DEFAULT_JOINTS_PER_VERTEX = 4

#: ``"auto"`` diffuses the weights only when the vertices times the joints are at most this:
#: the solve holds about eight dense arrays of that size (64 bytes an entry, 32 MiB here) and
#: its steps grow with the mesh's resolution. On horse.ply (48,485 vertices, 30 joints: 1.45M
#: entries) the conjugate gradients took 44 steps and 0.32 s, 46% of the rig, against 0.03 s
#: for the whole bind without them; a 1M-triangle mesh would need 1.3 GiB more. The 62
#: artist-rigged models that chose :data:`forcerig.binding.skinning.DEFAULT_DIFFUSION` have at most
#: 7,136 vertices, all under this cap with up to 73 joints; the benchmark meshes of 10k-20k
#: triangles are under it.
#: Above it the weights stay as the weighting gives them (shepard, exponent
#: :data:`forcerig.binding.skinning.DEFAULT_POWER`), not diffused; an explicit ``diffusion=c`` is
#: applied at any size.
MAX_DIFFUSED_ENTRIES = 2**19


#: The default ray backend: Embree when embreex is installed, else the octree.
DEFAULT_BACKEND = "auto"

#: The ray backends: ``auto`` picks Embree when embreex is installed, else the octree.
RAY_BACKENDS = (DEFAULT_BACKEND, "embree", "octree")

#: The default method: the paper's pipeline with the fixes real meshes need.
DEFAULT_METHOD = "forcerig"

#: ``forcerig``: the paper's pipeline with the fixes real meshes need; ``paper``: the literal one.
METHODS = (DEFAULT_METHOD, "paper")

#: The default joint placement along the cleaned chains (forcerig.skeleton.place_joints).
DEFAULT_PLACEMENT = "rules"

#: The joint placements by name; ``placement`` also takes the path of a placement file.
PLACEMENTS = (DEFAULT_PLACEMENT, "even", "learned")

#: The paper's "about 100 rays" per interior point (§3.1).
DEFAULT_N_RAYS = 100

#: Lattice directions: rays along a grid line reuse each other's hits (see ``force.py``).
DEFAULT_DIRECTIONS = "lattice"

#: The direction sets of :func:`forcerig.field.directions.ray_directions`.
DIRECTION_SETS = (DEFAULT_DIRECTIONS, "fibonacci")

#: Default *Octree-Level* (paper §3.2): the depth of the octree over the bounding cube of the
#: model, which fills the unit cube, so the smallest leaves are 1/128 of it (half the default
#: voxel). Chosen by measuring the force-field rays of homer, spot, armadillo and nut at levels
#: 5-9 (benchmarks/bench_rays.py, one core, CPU time): 7 is the fastest or within about 10% of
#: the fastest on each. Shallower trees keep tens of triangles per leaf on the 86k-triangle
#: armadillo (level 5: 3x slower); deeper ones walk more nodes than they save in triangle tests
#: (level 9 holds 15 leaf entries per triangle there and is 10-20% slower).
DEFAULT_OCTREE_LEVEL = 7

#: Valid ray counts (about how many directions per interior point, paper §3.1), inclusive.
N_RAYS_RANGE = (6, 10000)

#: Valid *Octree-Level* values (paper §3.2), inclusive.
OCTREE_LEVEL_RANGE = (1, 12)

#: Output formats and their file suffixes; the first is the default.
FORMATS = {"glb": ".glb", "json": ".json", "rignet": ".txt", "fbx": ".fbx"}

#: The default output format: a skinned glTF binary.
DEFAULT_FORMAT = "glb"

#: The ``end_isolation`` of the thinning (forcerig.skeleton.thinning.thin) that keeps every curve end:
#: all the other points of the 5x5x5 box around an end (the paper's thinning has no end rule).
KEEP_EVERY_END = 124

#: A skeleton with fewer joints has no bone: nothing of the model can be posed.
MIN_USABLE_JOINTS = 2

#: The finest local refinement of the voxel grid where it misses thin parts, as a factor of
#: *Voxel-Size* (forcerig.voxels.refine, the paper's multi-resolution future work, §5): 1 turns it
#: off.
DEFAULT_MAX_REFINEMENT = 8

#: The refinement caps ``max_refinement`` takes.
MAX_REFINEMENTS = (1, 2, 4, 8, 16)


#: Environment variable that caps the threads one rig casts rays with (default: the cores,
#: at most 8); ``forcerig batch`` gives each of its workers its share of the cores with it.
THREADS_VARIABLE = "FORCERIG_THREADS"


def ray_threads() -> int:
    """Threads one rig casts rays and sums forces with: ``$FORCERIG_THREADS`` when it is a
    positive whole number, else the number of cores, at most 8."""
    import os

    value = os.environ.get(THREADS_VARIABLE, "")
    if value.strip().isdigit() and int(value) > 0:
        return int(value)
    return max(1, min(8, os.cpu_count() or 1))
