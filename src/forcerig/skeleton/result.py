"""The skeleton a rig carries (the result of :func:`forcerig.skeleton.skeletonize`): the class
lives with the other result types in :mod:`forcerig.core.results`."""

from ..core.results import Skeleton

__all__ = ["Skeleton"]
