"""Geometry helpers over triangle meshes, knowing no grid: winding numbers and topology (parts,
orientation, edges)."""
