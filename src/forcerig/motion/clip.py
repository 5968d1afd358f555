"""A motion clip: a skeleton with its reference pose and per-frame local transforms.

Every reader (:mod:`.bvh`, :mod:`.gltf_clip`, :mod:`.fbx_clip`) returns a :class:`Clip`;
:func:`read_clip` picks the reader by the file's suffix, or the shipped clip by name
(:mod:`.library`). Rotations are :class:`scipy.spatial.transform.Rotation` quaternions in
scipy's ``xyzw`` order, as glTF stores them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..core.errors import InputError

__all__ = ["Clip", "read_clip", "CLIP_SUFFIXES"]

#: File suffixes :func:`read_clip` reads.
CLIP_SUFFIXES = (".bvh", ".glb", ".gltf", ".fbx")


@dataclass(frozen=True, eq=False)
class Clip:
    """One animation on the skeleton it was authored on.

    Attributes
    ----------
    name : str
        The animation's name (the glTF animation's, the file's stem for BVH).
    names : tuple of str
        Bone names, ``n`` of them, parents before children.
    parents : (n,) int64
        Parent bone, -1 for roots (a clip may hold several roots: IK helpers, armatures).
    rest_translations : (n, 3) float64
        Local translation of each bone in the reference pose (the BVH offsets; glTF's bind pose).
    rest_rotations : (n, 4) float64
        Local rotation (``xyzw``) of each bone in the reference pose.
    rest_scales : (n, 3) float64
        Local scale in the reference pose.
    rotations : (f, n, 4) float64
        Local rotation of every bone in every frame (``xyzw`` unit quaternions).
    translations : (f, n, 3) float64
        Local translation of every bone in every frame: the roots' translation is the root
        motion; other bones keep their offset unless the file keys them (Quaternius' IK feet).
    scales : (f, n, 3) float64
        Local scale of every bone in every frame (ones for BVH).
    fps : float
        Frames per second; frame ``k`` is at ``k / fps`` seconds.
    roles : tuple of (str or None)
        Role of each bone (:mod:`forcerig.body.roles`), None where unknown.
    plan : str or None
        The body plan the clip is for (``humanoid``, ``quadruped`` ...), None when unknown.
    source : str
        The file it came from.
    up : (3,) float64 or None
        The clip's up axis where the file states it (Y for glTF), else None (found from the
        skeleton when retargeting).
    """

    name: str
    names: tuple
    parents: np.ndarray
    rest_translations: np.ndarray
    rest_rotations: np.ndarray
    rest_scales: np.ndarray
    rotations: np.ndarray
    translations: np.ndarray
    scales: np.ndarray
    fps: float
    roles: tuple
    plan: str | None
    source: str
    up: np.ndarray | None = None

    @property
    def n_frames(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def n_bones(self) -> int:
        return len(self.names)

    @property
    def duration(self) -> float:
        """Seconds from the first frame to the last."""
        return (self.n_frames - 1) / self.fps if self.n_frames > 1 else 0.0

    def rest_world(self) -> tuple[np.ndarray, np.ndarray]:
        """World matrices of the reference pose: ``(n, 4, 4)`` float64, and the ``(n, 3)``
        positions."""
        local = trs_matrices(self.rest_translations[None], self.rest_rotations[None],
                             self.rest_scales[None])[0]
        world = forward_kinematics(self.parents, local[None])[0]
        return world, world[:, :3, 3].copy()

    def world(self) -> np.ndarray:
        """``(f, n, 4, 4)`` float64 world matrices of every bone in every frame."""
        local = trs_matrices(self.translations, self.rotations, self.scales)
        return forward_kinematics(self.parents, local)

    def with_roles(self, roles, plan=None) -> "Clip":
        """This clip with ``roles`` (one per bone) and ``plan``."""
        import dataclasses

        return dataclasses.replace(self, roles=tuple(roles), plan=plan if plan else self.plan)


def trs_matrices(translations, rotations, scales) -> np.ndarray:
    """``(..., 4, 4)`` matrices ``T R S`` from ``(..., 3)`` translations, ``(..., 4)`` ``xyzw``
    rotations and ``(..., 3)`` scales."""
    translations = np.asarray(translations, dtype=np.float64)
    shape = translations.shape[:-1]
    out = np.zeros(shape + (4, 4))
    rot = Rotation.from_quat(np.asarray(rotations, dtype=np.float64).reshape(-1, 4)).as_matrix()
    out[..., :3, :3] = rot.reshape(shape + (3, 3)) * np.asarray(scales, np.float64)[..., None, :]
    out[..., :3, 3] = translations
    out[..., 3, 3] = 1.0
    return out


def forward_kinematics(parents, local: np.ndarray) -> np.ndarray:
    """World matrices ``(f, n, 4, 4)`` from local ones along ``parents`` (parents first)."""
    world = np.empty_like(local)
    for j, parent in enumerate(np.asarray(parents)):
        world[:, j] = local[:, j] if parent < 0 else world[:, parent] @ local[:, j]
    return world


def rotation_part(matrices: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotations of ``(..., 4, 4)`` or ``(..., 3, 3)`` matrices holding a
    positive scale (each column divided by its length)."""
    linear = np.asarray(matrices)[..., :3, :3]
    return linear / np.linalg.norm(linear, axis=-2, keepdims=True)


def read_clip(spec, *, library=None, plan=None) -> Clip:
    """Read a clip from a file (BVH, glTF/GLB, FBX through Blender) or a shipped clip's name.

    Parameters
    ----------
    spec : str or os.PathLike
        A path, or the name of a clip of the shipped library (``walk``, ``run`` ...).
    library : str, optional
        The library's folder (default: the package's ``data/clips``).
    plan : str, optional
        For a shipped clip's name: the body plan it is wanted for (``walk`` exists for
        humanoids and quadrupeds).

    Returns
    -------
    Clip

    Raises
    ------
    InputError
        No such file or clip, an unknown suffix, or a file that cannot be read (the message
        says what is wrong in it).
    """
    text = os.fspath(spec)
    suffix = os.path.splitext(text)[1].lower()
    if not os.path.exists(text) and suffix not in CLIP_SUFFIXES:
        from .library import library_clip

        return library_clip(text, plan=plan, folder=library)
    if not os.path.exists(text):
        raise InputError("no such clip file", text)
    if os.path.isdir(text):
        raise InputError("is a folder, not a clip file", text)
    if suffix == ".bvh":
        from .bvh import read_bvh

        return read_bvh(text)
    if suffix in (".glb", ".gltf"):
        from .gltf_clip import read_gltf_clip

        return read_gltf_clip(text)
    if suffix == ".fbx":
        from .fbx_clip import read_fbx_clip

        return read_fbx_clip(text)
    raise InputError(f"is not a clip forcerig reads (suffix {suffix or 'none'}; it reads "
                     f"{', '.join(CLIP_SUFFIXES)} or a shipped clip's name)", text)
