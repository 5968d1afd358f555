"""The pipeline's result types, in one module that imports no stage.

:class:`Model` (stage 1, §3), :class:`Grid` (stage 2, §3.1), :class:`ForceField` (stages 5-6,
§3.1-3.2, §5), :class:`Skeleton` (stages 7-13, §3.3), :class:`Binding` (stage 17, §3.4) and
:class:`Rig`, all frozen dataclasses; the arrays of a model, grid, force field and skeleton are
made read-only as the result is made (:class:`ReadOnlyArrays`). Export, reference reading and
evaluation import them from here without loading any numerical stage; the stage modules
import them from here too, so ``forcerig.io.model.Model``, ``forcerig.field.force.ForceField`` and the
other old paths still name the same classes.

References
----------
.. [1] Liu, Wu, Ma, Liang, Ouhyoung. Automatic Animation Skeleton Construction Using
   Repulsive Force Field. Pacific Graphics 2003.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

import numpy as np

from .options import RigOptions


def read_only(array: np.ndarray) -> np.ndarray:
    """``array`` as a C-contiguous array that cannot be written: the arrays of every frozen
    result (a copy only when it is not contiguous already)."""
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array


class ReadOnlyArrays:
    """Base of the frozen results that stages hand on (:class:`Model`, :class:`Grid`,
    :class:`ForceField`, :class:`Skeleton`, the refinement's pieces): every numpy array one is
    made with is made read-only (:func:`read_only`: in place, a copy only when it is not
    C-contiguous) as the result is made, here and nowhere else, so that no stage has to
    remember to and no later stage can write into an earlier one's arrays."""

    def __post_init__(self):
        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            if isinstance(value, np.ndarray):
                object.__setattr__(self, item.name, read_only(value))


@dataclass(frozen=True, eq=False)
class Model(ReadOnlyArrays):
    """A triangle mesh merged into one model and normalised into the unit cube.

    Attributes
    ----------
    vertices : (n, 3) float64
        Merged vertices (exact duplicates of the input joined) in unit-cube coordinates.
    faces : (m, 3) int64
        Triangles over ``vertices``, in the input's face order, each part oriented consistently
        and outward where the part is closed (so winding numbers are +1 inside).
    part : (m,) int32
        Which connected part each triangle belongs to, numbered by first appearance: faces are
        connected across edges that exactly two of them share (see
        :func:`forcerig.geometry.topology.face_parts`), so meshes of a scene, overlapping closed pieces
        and pieces glued along non-manifold seams are separate parts.
    input_vertices : (n_in, 3) float64
        The input's vertices in its own coordinates and order; outputs refer to these.
    input_faces : (m, 3) int64
        The triangles over ``input_vertices``.
    merged_index : (n_in,) int64
        For each input vertex, its merged vertex: ``vertices[merged_index]`` is the input in
        unit coordinates.
    scale : float
        ``unit = (input - offset) * scale``.
    offset : (3,) float64
        See ``scale``.
    source : str
        The file the model came from, or a short description for in-memory meshes.
    uv : (n_in, 2) float64 or None
        Texture coordinates of the input vertices, where the input had them.
    visual : object or None
        The input's trimesh visual (materials, textures), kept for export.
    """

    vertices: np.ndarray
    faces: np.ndarray
    part: np.ndarray
    input_vertices: np.ndarray
    input_faces: np.ndarray
    merged_index: np.ndarray
    scale: float
    offset: np.ndarray
    source: str
    uv: np.ndarray | None = None
    visual: object | None = field(default=None, repr=False)

    @property
    def n_parts(self) -> int:
        """Number of connected parts."""
        return int(self.part.max()) + 1 if len(self.part) else 0

    def to_input(self, points: np.ndarray) -> np.ndarray:
        """Map ``(k, 3)`` unit-cube points back to the input's coordinates."""
        return np.asarray(points, dtype=np.float64) / self.scale + self.offset

    def to_unit(self, points: np.ndarray) -> np.ndarray:
        """Map ``(k, 3)`` points in the input's coordinates into the unit cube."""
        return (np.asarray(points, dtype=np.float64) - self.offset) * self.scale

    def length_to_input(self, lengths):
        """Convert lengths measured in the unit cube to the input's units."""
        return np.asarray(lengths, dtype=np.float64) / self.scale


@dataclass(frozen=True, eq=False)
class Grid(ReadOnlyArrays):
    """The voxel grid over a model and its interior voxels.

    Attributes
    ----------
    origin : (3,) float64
        Unit-cube position of the grid's lowest corner; voxel ``(i, j, k)`` has its centre at
        ``origin + (i + 0.5, j + 0.5, k + 0.5) * voxel_size``.
    voxel_size : float
        Edge of a voxel, as a fraction of the unit cube (the paper's *Voxel-Size*).
    shape : (3,) int
        Number of voxels along x, y, z.
    interior : (nx, ny, nz) bool
        True where the voxel centre is inside the model.
    voxels : (k, 3) int32
        Grid indices of the interior voxels, in C order of the grid.
    centers : (k, 3) float64
        Unit-cube centres of the interior voxels, in the order of ``voxels``.
    skin_faces : (m,) bool
        Faces on the outer skin; False for faces buried inside another part of the solid.
    empty_parts : tuple of int
        Parts of the model that hold no interior voxel at this voxel size.
    """

    origin: np.ndarray
    voxel_size: float
    shape: tuple
    interior: np.ndarray
    voxels: np.ndarray
    centers: np.ndarray
    skin_faces: np.ndarray
    empty_parts: tuple

    @property
    def n_interior(self) -> int:
        return len(self.voxels)

    @functools.cached_property
    def row_index(self) -> np.ndarray:
        """(nx, ny, nz) int32, read-only: each interior voxel's row in ``voxels``, -1 elsewhere.

        Made once per grid: the skeleton stage looks voxels up in it from five places.
        """
        index = np.full(self.shape, -1, dtype=np.int32)
        index[tuple(self.voxels.T)] = np.arange(self.n_interior, dtype=np.int32)
        index.flags.writeable = False
        return index

    def centers_of(self, voxels: np.ndarray) -> np.ndarray:
        """Unit-cube centres of ``(k, 3)`` integer voxel indices."""
        return self.origin + (np.asarray(voxels, dtype=np.float64) + 0.5) * self.voxel_size

    def voxel_of(self, points: np.ndarray) -> np.ndarray:
        """Integer voxel index ``(k, 3)`` holding each unit-cube point (clipped to the grid)."""
        index = np.floor((np.asarray(points, dtype=np.float64) - self.origin) / self.voxel_size)
        return np.clip(index, 0, np.asarray(self.shape) - 1).astype(np.int64)


@dataclass(frozen=True, eq=False)
class ForceField(ReadOnlyArrays):
    """The repulsive force at every interior voxel centre (paper §3.1).

    All lengths and forces here are in the unit cube the paper works in; use
    ``model.to_input`` and ``model.length_to_input`` for the input's coordinates.

    Attributes
    ----------
    model : Model
    grid : Grid
        The voxel grid; its ``voxels`` and ``centers`` give the k interior points, in order.
    directions : (n_rays, 3) float64
        The unit ray directions s_i.
    weights : (n_rays,) float64
        Each direction's weight w_i (its share of the sphere, mean 1; all 1 when the
        directions are evenly spread).
    vectors : (k, 3) float64
        F(p) = sum_i w_i |r_i - p|^-2 s_i over the rays that hit the skin.
    magnitude : (k,) float64
        |F(p)|.
    shortest : (k,) float64
        Shortest hit distance from p; ``inf`` if every ray escaped.
    escaped : (k,) int32
        Rays from p that left through a hole and contributed nothing.
    backend : str
        The ray backend used.
    rays_cast : int
        Rays actually cast: on the lattice, fewer than the point-direction pairs, since the
        points along one grid line share their hits.
    timings : dict of str to float
        Seconds spent per stage (``load``, ``voxelize``, ``scene``, ``rays``, and ``refine``
        when the refinement ran); ``rays`` includes the fine grids' rays, ``refine`` the rest
        of the refinement.
    refined : tuple of RefinedField
        Force fields on finer local grids where the base grid misses thin parts
        (:func:`forcerig.voxels.refine.refine_field`, paper §5); empty when none is needed.
    """

    model: Model
    grid: Grid
    directions: np.ndarray
    weights: np.ndarray
    vectors: np.ndarray
    magnitude: np.ndarray
    shortest: np.ndarray
    escaped: np.ndarray
    backend: str
    rays_cast: int
    timings: dict = field(default_factory=dict)
    refined: tuple = ()

    @property
    def n_points(self) -> int:
        return len(self.magnitude)

    @property
    def n_pairs(self) -> int:
        """Point-direction pairs: the terms of the force's sums."""
        return int(self.n_points * len(self.directions))

    @property
    def n_rays_cast(self) -> int:
        return int(self.rays_cast)

    @property
    def n_escaped(self) -> int:
        return int(self.escaped.sum())

    def to_grid(self, values: np.ndarray, fill=np.nan) -> np.ndarray:
        """Scatter ``(k,)`` per-point values into an ``(nx, ny, nz)`` array."""
        out = np.full(self.grid.shape, fill, dtype=np.result_type(values, np.float64))
        out[tuple(self.grid.voxels.T)] = values
        return out


@dataclass(frozen=True, eq=False)
class Skeleton(ReadOnlyArrays):
    """An animation skeleton: a tree of joints, in the input's coordinates.

    Attributes
    ----------
    positions : (j, 3) float64
        Joint positions in the input mesh's own coordinates.
    parents : (j,) int64
        Parent of each joint, -1 for the root (joint 0). Parents come before children.
    names : tuple of str
        Unique joint names: ``root``, ``joint_01``, ... from the skeleton stages; named by
        their roles or, without roles, by chain and side (``Spine_02``, ``Limb1_03.L``) by
        the body stage (:func:`forcerig.body.names.name_bones`).
    surface_distance : (j,) float64
        Shortest distance from each joint to the surface (input units), from the force field.
    force : (j,) float64
        Repulsive force magnitude at each joint (unit-cube units, paper §3.1).
    edges : (e, 2) int64
        The skeleton's own graph, which may hold loops (a torus gives one); the hierarchy is a
        spanning tree of it. Each row is a pair of joint indices, lower first.
    roles : tuple of (str or None), or None
        One role per joint (:mod:`forcerig.body.roles`: ``hips``, ``forearm.L``, ...), None
        for a joint with no role; None when no body stage ran.
    """

    positions: np.ndarray
    parents: np.ndarray
    names: tuple
    surface_distance: np.ndarray
    force: np.ndarray
    edges: np.ndarray
    roles: tuple | None = None

    @property
    def n_joints(self) -> int:
        return len(self.parents)

    @property
    def bones(self) -> np.ndarray:
        """``(j - 1, 2) int64``: (parent, child) for every joint but the root."""
        child = np.flatnonzero(self.parents >= 0)
        return np.stack([self.parents[child], child], axis=1).astype(np.int64)

    @property
    def children(self) -> list[list[int]]:
        kids: list[list[int]] = [[] for _ in range(self.n_joints)]
        for child, parent in enumerate(self.parents):
            if parent >= 0:
                kids[int(parent)].append(child)
        return kids


@dataclass(frozen=True, eq=False)
class Body:
    """What body a model is: its plan, orientation and rest pose.

    Attributes
    ----------
    plan : str
        One of :data:`forcerig.body.roles.PLANS`: ``humanoid``, ``quadruped``, ``winged``,
        ``multilegged``, ``limbless``, ``generic``.
    confidence : float
        In [0, 1]: how clearly the shape and skeleton fit ``plan`` (1 when the user chose it).
    up : (3,) float64
        Unit vector, the model's up direction in the input's frame.
    front : (3,) float64
        Unit vector orthogonal to ``up``: the direction the model faces, in the input's frame.
        The character's left is ``cross(up, front)``.
    rest_pose : str
        ``T``, ``A`` or ``other`` (humanoids; ``other`` for the other plans).
    naming : str
        The naming convention of the bones (``mixamo``, ``unity``, ``vrm``, ``ue``,
        ``blender``, or the plan's own scheme).
    """

    plan: str
    confidence: float
    up: np.ndarray
    front: np.ndarray
    rest_pose: str = "other"
    naming: str = ""


@dataclass(frozen=True, eq=False)
class Binding:
    """Skin weights: each input vertex bound to at most S joints.

    Attributes
    ----------
    joints : (n, S) int64
        Joint indices per input vertex (in the input's vertex order); unused slots hold 0.
    weights : (n, S) float64
        Non-negative weights, each row summing to 1; unused slots hold 0.
    method : str
        The binding that produced them (``rigid``, ``smooth``, ...).
    """

    joints: np.ndarray
    weights: np.ndarray
    method: str

    def dense(self, n_joints: int) -> np.ndarray:
        """``(n, n_joints) float64`` weight matrix."""
        out = np.zeros((len(self.joints), n_joints))
        rows = np.repeat(np.arange(len(self.joints)), self.joints.shape[1])
        np.add.at(out, (rows, self.joints.ravel()), self.weights.ravel())
        return out


@dataclass(frozen=True, eq=False)
class Rig:
    """A skinned model: the mesh, its skeleton and the skin weights.

    Attributes
    ----------
    model : Model
        The input mesh (``input_vertices``/``input_faces`` in the input's frame and order).
    skeleton : Skeleton
        Joints in the input's coordinates.
    binding : Binding
        Weights per input vertex.
    options : RigOptions
        The options that made it.
    field : ForceField or None
        The force field it was built from (None for a rig read from a file).
    timings : dict of str to float
        Seconds per stage.
    body : Body or None
        The body plan, orientation and rest pose (None when no body stage ran).
    """

    model: Model
    skeleton: Skeleton
    binding: Binding
    options: RigOptions = dataclasses.field(default_factory=RigOptions)
    field: ForceField | None = None
    timings: dict = dataclasses.field(default_factory=dict)
    body: Body | None = None
