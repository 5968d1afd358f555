"""Reading files: the mesh formats and their checks, the OBJ scanner, the GLB container,
mesh loading (stage 1, §3), reference rigs, and atomic writes."""
