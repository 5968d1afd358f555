"""Stage 2 (§3.1): the interior voxels, what a voxel size costs in memory, and the
multi-resolution grids of thin parts."""
