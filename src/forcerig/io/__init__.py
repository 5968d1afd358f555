"""Reading files: the mesh formats and their checks, the OBJ scanner, the GLB container,
mesh loading (stage 1, §3), a skinned .glb read back into a rig, reference rigs, and atomic
writes."""
