"""Geometry helpers over triangle meshes, knowing no grid: topology (parts, orientation, edges,
the bounds of the used vertices)."""
