"""Stage 2 (§3.1): the interior voxels, and the multi-resolution grids of thin parts."""
