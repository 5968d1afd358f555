"""Skinned glTF 2.0 binary (``.glb``): writing (:mod:`.writer`); reading back
(:mod:`forcerig.io.gltf_rig`) and the binary container both use (:mod:`forcerig.io.glb`) live
with the other readers in :mod:`forcerig.io`.

What the file holds (and what the Khronos glTF Validator checks clean):

- one mesh, one primitive: ``POSITION`` (float, with min/max), ``NORMAL`` (unit), the input's
  ``TEXCOORD_0`` and base-colour texture/material where the model keeps them, vertex colours
  as ``COLOR_0``, and ``JOINTS_n``/``WEIGHTS_n`` (sets of four: unsigned byte or short joints,
  float weights summing to 1 in float32; unused slots joint 0 weight 0);
- one node per joint, named as the skeleton names it (:func:`forcerig.body.names.name_bones`:
  ``Hips``, ``LeftForeArm`` ... or ``Spine_02``, ``Limb1_03.L``), parents before children, its
  rest the joint's frame (:func:`forcerig.body.frames.bone_frames`: +Y along the bone toward
  its child, +Z toward the front, rolls mirrored between the sides) as a rotation and a
  translation in its parent's frame; the root joint node and the skinned mesh node are the
  scene's roots, the mesh node with no transform of its own;
- a skin whose ``inverseBindMatrices`` are the inverses of the joints' rest transforms
  ``[W_j | p_j]``, stored column-major;
- an animation ``demo`` that bends each limb in turn (joint rotations about the bind pose);
- the skeleton's surface distances, forces, graph edges, roles, the body (plan, confidence,
  up, front, rest pose, naming), the bone-axes convention, the binding method and the options
  used, in the skin's ``extras.forcerig``, so :func:`read_glb` gets the rig back.

Vertices are the model's ``input_vertices`` in the input's order and frame; triangles are its
``input_faces``. The output depends only on the rig: the same rig gives the same bytes.
"""

from __future__ import annotations

from ...io.glb import node_matrix, pack_glb, parse_glb, read_accessor
from ...io.gltf_rig import read_glb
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
