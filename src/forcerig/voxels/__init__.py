"""Stage 2 (§3.1): the interior voxels (the surface in the grid, the winding numbers that
settle what it leaves unsure: the inside test later stages ask too), what a voxel size costs in
memory, and the multi-resolution grids of thin parts."""
