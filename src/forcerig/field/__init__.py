"""Stages 3-6 (§3.1-3.2, §5): directions, ray casting (octree, Embree), the repulsive
force field and buried voxels."""
