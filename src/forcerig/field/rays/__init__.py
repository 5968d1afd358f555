"""First-hit ray casting behind one signature, with interchangeable backends.

``build_scene(vertices, faces, backend=...)`` returns a scene whose ``first_hit(origins,
directions)`` gives, for every ray, the distance to the first triangle it hits (``inf`` when it
escapes) and that triangle's index (-1). Backends:

``octree``
    The paper's octree (§3.2), triangles assigned to child nodes by projection, in numba.
``embree``
    Intel Embree through ``embreex``: the fastest, used by ``auto`` when it imports.

Directions must be unit vectors, so that distances are lengths.
"""

from __future__ import annotations

import numpy as np

from ...core.defaults import DEFAULT_BACKEND, DEFAULT_OCTREE_LEVEL
from ...core.defaults import RAY_BACKENDS as BACKENDS
from ...core.errors import MissingDependencyError, OptionError


def available_backends() -> list[str]:
    """The concrete backends that can run here (``octree`` always can)."""
    found = ["octree"]
    try:
        import embreex  # noqa: F401

        found.insert(0, "embree")
    except ImportError:
        pass
    return found


def resolve_backend(backend: str) -> str:
    """Turn ``auto`` into a concrete backend and check that the one asked for can run."""
    if backend not in BACKENDS:
        raise OptionError(f"unknown ray backend {backend!r}; use one of {', '.join(BACKENDS)}")
    available = available_backends()
    if backend == "auto":
        return available[0]
    if backend not in available:
        raise MissingDependencyError(
            f"the {backend!r} ray backend needs the embreex package: pip install embreex"
        )
    return backend


def build_scene(vertices: np.ndarray, faces: np.ndarray, *, backend: str = DEFAULT_BACKEND,
                octree_level: int | None = None):
    """Build a ray-casting scene over the triangles ``vertices[faces]``.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    backend : {"auto", "embree", "octree"}
    octree_level : int, optional
        Depth of the octree (the paper's *Octree-Level*); only the ``octree`` backend uses it.

    Returns
    -------
    scene
        An object with ``backend`` (str) and ``first_hit(origins, directions)`` returning
        ``distances : (k,) float64`` (``inf`` on a miss) and ``faces : (k,) int64`` (-1).
    """
    backend = resolve_backend(backend)
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if backend == "embree":
        from .embree import EmbreeScene

        return EmbreeScene(vertices, faces)
    from .octree import OctreeScene

    return OctreeScene(vertices, faces,
                       level=DEFAULT_OCTREE_LEVEL if octree_level is None else octree_level)
