"""Stage 14 (§3.4): skin weights binding the mesh to the skeleton."""
