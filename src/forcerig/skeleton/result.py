"""The skeleton a rig carries (the result of :func:`forcerig.skeleton.skeletonize`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Skeleton:
    """An animation skeleton: a tree of joints, in the input's coordinates.

    Attributes
    ----------
    positions : (j, 3) float64
        Joint positions in the input mesh's own coordinates.
    parents : (j,) int64
        Parent of each joint, -1 for the root (joint 0). Parents come before children.
    names : tuple of str
        Stable joint names: ``root``, ``joint_01``, ...
    surface_distance : (j,) float64
        Shortest distance from each joint to the surface (input units), from the force field.
    force : (j,) float64
        Repulsive force magnitude at each joint (unit-cube units, paper §3.1).
    edges : (e, 2) int64
        The skeleton's own graph, which may hold loops (a torus gives one); the hierarchy is a
        spanning tree of it. Each row is a pair of joint indices, lower first.
    """

    positions: np.ndarray
    parents: np.ndarray
    names: tuple
    surface_distance: np.ndarray
    force: np.ndarray
    edges: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.parents)

    @property
    def bones(self) -> np.ndarray:
        """``(j - 1, 2) int64``: (parent, child) for every joint but the root."""
        child = np.flatnonzero(self.parents >= 0)
        return np.stack([self.parents[child], child], axis=1).astype(np.int64)

    @property
    def children(self) -> list[list[int]]:
        kids: list[list[int]] = [[] for _ in range(self.n_joints)]
        for child, parent in enumerate(self.parents):
            if parent >= 0:
                kids[int(parent)].append(child)
        return kids
