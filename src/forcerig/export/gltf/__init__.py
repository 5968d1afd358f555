"""Skinned glTF 2.0 binary (``.glb``): writing (:mod:`.writer`), reading back (:mod:`.reader`)
and the binary container both use (:mod:`forcerig.io.glb`).

What the file holds (and what the Khronos glTF Validator checks clean):

- one mesh, one primitive: ``POSITION`` (float, with min/max), ``NORMAL`` (unit), the input's
  ``TEXCOORD_0`` and base-colour texture/material where the model keeps them, vertex colours
  as ``COLOR_0``, and ``JOINTS_n``/``WEIGHTS_n`` (sets of four: unsigned byte or short joints,
  float weights summing to 1 in float32; unused slots joint 0 weight 0);
- one node per joint, parents before children, with the bind-pose translation relative to the
  parent and no rotation; the root joint node and the skinned mesh node are the scene's roots,
  the mesh node with no transform of its own;
- a skin whose ``inverseBindMatrices`` are ``T(-p_j)``, stored column-major;
- an animation ``demo`` that bends each limb in turn (joint rotations about the bind pose);
- the skeleton's surface distances, forces, graph edges, the binding method and the options
  used, in the skin's ``extras.forcerig``, so :func:`read_glb` gets the rig back.

Vertices are the model's ``input_vertices`` in the input's order and frame; triangles are its
``input_faces``. The output depends only on the rig: the same rig gives the same bytes.
"""

from __future__ import annotations

from ...io.glb import node_matrix, pack_glb, parse_glb, read_accessor
from .reader import read_glb
from .writer import (
    DEMO_JOINT_DEGREES, DEMO_LIMB_DEGREES, DEMO_SECONDS_PER_LIMB, demo_keyframes, glb_bytes,
    static_glb_bytes, write_glb,
)

__all__ = [
    "DEMO_JOINT_DEGREES",
    "DEMO_LIMB_DEGREES",
    "DEMO_SECONDS_PER_LIMB",
    "demo_keyframes",
    "glb_bytes",
    "node_matrix",
    "pack_glb",
    "parse_glb",
    "read_accessor",
    "read_glb",
    "static_glb_bytes",
    "write_glb",
]
