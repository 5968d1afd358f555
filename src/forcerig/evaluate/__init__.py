"""Measure a rig against an artist's rig of the same mesh, the way the rigging literature does.

Skeleton metrics (RigNet [1]_, MagicArticulate [2]_): Chamfer distances between joints
(CD-J2J), from joints to bones (CD-J2B) and between bones (CD-B2B); precision and recall of
joints and the IoU of a one-to-one joint matching, a joint matching when it lies within the
local shape diameter at the reference joint; the joint counts. Skinning metrics, for weights
bound to the reference skeleton: the mean L1 distance between weight vectors, precision and
recall of the joints that influence each vertex, and the deformation error of linear blend
skinning under random poses of the reference skeleton.

Every distance can be divided by a ``scale``, the longest side of the mesh's bounding box
(:func:`bbox_scale`), as those papers report them. All functions are plain functions over arrays;
none modifies its inputs, and all are deterministic (random poses come from a seed).

The package holds one module a task: :mod:`.metrics` (skeleton metrics), :mod:`.skin`
(skinning metrics; poses by :mod:`forcerig.motion.posing`), :mod:`.rigs` (every metric of a
rig at once), :mod:`.references` (references from rigs, rig files and artists' glTF binaries),
:mod:`.dataset` (rig files and whole data sets measured) and :mod:`.report` (the figures as
terminal lines and Markdown); every name is importable from here.

References
----------
.. [1] Xu, Zhou, Kalogerakis, Landreth, Singh. RigNet: Neural Rigging for Articulated
   Characters. ACM Transactions on Graphics 39(4) (SIGGRAPH 2020), §6.
.. [2] Song, Zhang, et al. MagicArticulate: Make Your 3D Models Articulation-Ready. CVPR 2025,
   §5 (evaluation metrics, following [1]).
"""

from __future__ import annotations

from .metrics import (
    INFLUENCE_THRESHOLD, SHAPE_DIAMETER_RAYS, DEFAULT_N_POSES, DEFAULT_MAX_ANGLE,
    DEFAULT_BONE_SAMPLES, PAPER_BINDING, bbox_scale, scaled, point_segment_distances, sample_bones, cd_j2j,
    j2b_directed, cd_j2b, cd_b2b, local_shape_diameter, pair_distances, surface_tolerance,
    joint_precision_recall, match_joints, joint_iou,
)
from .skin import (
    normalize_weights, skin_l1, influence_precision_recall, random_rotations, depth_order,
    deformation_error,
)
from .rigs import METRICS, evaluate_skeleton, evaluate_skinning, skin_on_reference, evaluate_rig
from .report import METRIC_WORDS, metric_lines, format_report, summary_text, format_comparison
from .dataset import evaluate_files, TARGETS, evaluate_dataset
from .references import reference_from_rig, read_rig_file, read_reference_file, read_reference_glb

__all__ = [
    "INFLUENCE_THRESHOLD",
    "SHAPE_DIAMETER_RAYS",
    "DEFAULT_N_POSES",
    "DEFAULT_MAX_ANGLE",
    "DEFAULT_BONE_SAMPLES",
    "bbox_scale",
    "scaled",
    "point_segment_distances",
    "sample_bones",
    "cd_j2j",
    "j2b_directed",
    "cd_j2b",
    "cd_b2b",
    "local_shape_diameter",
    "pair_distances",
    "surface_tolerance",
    "joint_precision_recall",
    "match_joints",
    "joint_iou",
    "normalize_weights",
    "skin_l1",
    "influence_precision_recall",
    "random_rotations",
    "depth_order",
    "deformation_error",
    "METRICS",
    "METRIC_WORDS",
    "metric_lines",
    "evaluate_skeleton",
    "evaluate_skinning",
    "skin_on_reference",
    "evaluate_rig",
    "reference_from_rig",
    "read_rig_file",
    "read_reference_file",
    "evaluate_files",
    "TARGETS",
    "PAPER_BINDING",
    "format_report",
    "evaluate_dataset",
    "summary_text",
    "read_reference_glb",
    "format_comparison",
]
