"""Geometry helpers over triangle meshes: surface tests, winding numbers, topology."""
