"""Skinned glTF 2.0 binary (``.glb``) export and import, with pygltflib.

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

import dataclasses
import io
import json
import math
import os
import struct

import numpy as np

from ..errors import InputError
from ..tree import parents_first
from .atomic import atomic_write
from .skeleton_json import json_safe

FLOAT = 5126
UNSIGNED_BYTE = 5121
UNSIGNED_SHORT = 5123
UNSIGNED_INT = 5125
ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963

_COMPONENT_DTYPE = {
    5120: np.int8,
    UNSIGNED_BYTE: np.uint8,
    5122: np.int16,
    UNSIGNED_SHORT: np.uint16,
    UNSIGNED_INT: np.uint32,
    FLOAT: np.float32,
}
_TYPE_SIZE = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}

#: Seconds each limb takes to bend and straighten in the demo animation.
DEMO_SECONDS_PER_LIMB = 1.0
#: Total bend of one limb in the demo animation, spread over its joints.
DEMO_LIMB_DEGREES = 45.0
#: Largest rotation of one joint in the demo animation.
DEMO_JOINT_DEGREES = 30.0


# ---------------------------------------------------------------------------------------------
# Writing


class _Builder:
    """Accumulates one binary buffer with 4-byte aligned bufferViews, and the glTF objects."""

    def __init__(self):
        import pygltflib

        self.lib = pygltflib
        self.gltf = pygltflib.GLTF2(
            asset=pygltflib.Asset(version="2.0", generator=_generator()),
            scene=0,
        )
        self.data = bytearray()

    def view(self, payload: bytes, target: int | None = None) -> int:
        self.data.extend(b"\0" * (-len(self.data) % 4))
        view = self.lib.BufferView(
            buffer=0, byteOffset=len(self.data), byteLength=len(payload), target=target
        )
        self.data.extend(payload)
        self.gltf.bufferViews.append(view)
        return len(self.gltf.bufferViews) - 1

    def accessor(
        self,
        array: np.ndarray,
        kind: str,
        component: int,
        *,
        target: int | None = None,
        normalized: bool = False,
        minmax: bool = False,
    ) -> int:
        array = np.ascontiguousarray(array, dtype=_COMPONENT_DTYPE[component])
        width = _TYPE_SIZE[kind]
        count = len(array) if array.ndim else 1
        flat = array.reshape(count, width)
        extra = {}
        if minmax:
            extra["min"] = [_json_number(v) for v in flat.min(axis=0)]
            extra["max"] = [_json_number(v) for v in flat.max(axis=0)]
        accessor = self.lib.Accessor(
            bufferView=self.view(flat.astype(flat.dtype.newbyteorder("<")).tobytes(), target),
            byteOffset=0,
            componentType=component,
            normalized=True if normalized else None,
            count=count,
            type=kind,
            **extra,
        )
        self.gltf.accessors.append(accessor)
        return len(self.gltf.accessors) - 1

    def finish(self) -> bytes:
        self.data.extend(b"\0" * (-len(self.data) % 4))
        self.gltf.buffers = [self.lib.Buffer(byteLength=len(self.data))]
        self.gltf.set_binary_blob(bytes(self.data))
        return b"".join(self.gltf.save_to_bytes())


def _json_number(value):
    value = value.item() if hasattr(value, "item") else value
    if isinstance(value, float):
        return float(value)
    return int(value)


def _generator() -> str:
    from .. import __version__

    return f"forcerig {__version__}"


def _finite_list(values) -> list:
    """Floats for JSON, with None for NaN/inf (JSON has no NaN)."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, float).ravel()]


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray, model=None) -> np.ndarray:
    """``(n, 3) float64`` unit normals: area-weighted face normals summed per vertex.

    Where the model is given, input vertices that are one point of the surface (seams split by
    UVs) share one normal, so shading is smooth across seams. Vertices with no area around
    them get ``(0, 0, 1)`` so that every normal is of unit length.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    corner = vertices[faces]
    face_normal = np.cross(corner[:, 1] - corner[:, 0], corner[:, 2] - corner[:, 0])
    if model is not None and len(model.merged_index) == len(vertices):
        group = np.asarray(model.merged_index)
        n_groups = int(group.max()) + 1
    else:
        group = np.arange(len(vertices))
        n_groups = len(vertices)
    corners = group[faces].ravel()
    summed = np.stack(
        [
            np.bincount(corners, weights=np.repeat(face_normal[:, c], 3), minlength=n_groups)
            for c in range(3)
        ],
        axis=1,
    )
    normals = summed[group]
    length = np.linalg.norm(normals, axis=1)
    # Relative threshold: a normal summed from faces of size ~L^2 that cancels to ~eps L^2.
    scale = max(float(np.abs(face_normal).max(initial=0.0)), np.finfo(float).tiny)
    bad = length <= 1e-12 * scale
    normals[bad] = (0.0, 0.0, 1.0)
    length[bad] = 1.0
    return normals / length[:, None]


def _material(builder: _Builder, model) -> int:
    """Add the model's material (base colour, texture) or a plain one; return its index."""
    lib = builder.lib
    factor = [0.8, 0.8, 0.8, 1.0]
    metallic, roughness = 0.0, 0.7
    texture_info = None
    double_sided = None
    alpha_mode = None
    name = "forcerig"
    material = None
    visual = getattr(model, "visual", None) if model is not None else None
    if visual is not None and getattr(visual, "kind", None) == "texture":
        material = getattr(visual, "material", None)
        if material is not None and not hasattr(material, "baseColorTexture"):
            try:
                material = material.to_pbr()
            except Exception:  # trimesh materials without a PBR form: keep the plain one
                material = None
    if material is not None:
        name = getattr(material, "name", None) or name
        if material.baseColorFactor is not None:
            factor = [round(float(c) / 255.0, 6) for c in np.asarray(material.baseColorFactor)]
        if material.metallicFactor is not None:
            metallic = float(material.metallicFactor)
        if material.roughnessFactor is not None:
            roughness = float(material.roughnessFactor)
        if getattr(material, "doubleSided", False):
            double_sided = True
        mode = getattr(material, "alphaMode", None)
        if mode in ("MASK", "BLEND"):
            alpha_mode = mode
        image = material.baseColorTexture
        if image is not None and model.uv is not None:
            png = _png_bytes(image)
            if png is not None:
                builder.gltf.images.append(
                    lib.Image(bufferView=builder.view(png), mimeType="image/png")
                )
                builder.gltf.samplers.append(
                    lib.Sampler(magFilter=9729, minFilter=9987, wrapS=10497, wrapT=10497)
                )
                builder.gltf.textures.append(
                    lib.Texture(source=len(builder.gltf.images) - 1, sampler=len(builder.gltf.samplers) - 1)
                )
                texture_info = lib.TextureInfo(index=len(builder.gltf.textures) - 1)
    builder.gltf.materials.append(
        lib.Material(
            name=str(name),
            pbrMetallicRoughness=lib.PbrMetallicRoughness(
                baseColorFactor=factor,
                baseColorTexture=texture_info,
                metallicFactor=metallic,
                roughnessFactor=roughness,
            ),
            doubleSided=double_sided,
            alphaMode=alpha_mode,
        )
    )
    return len(builder.gltf.materials) - 1


def _png_bytes(image) -> bytes | None:
    """PNG bytes of a PIL image (deterministic: no time or text chunks)."""
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - trimesh textures need PIL
        return None
    if not isinstance(image, Image.Image):
        return None
    if image.mode not in ("1", "L", "LA", "P", "RGB", "RGBA"):
        image = image.convert("RGBA" if "A" in image.mode else "RGB")
    buffer = io.BytesIO()
    image.save(buffer, format="PNG", optimize=False)
    return buffer.getvalue()


def _vertex_colors(model) -> np.ndarray | None:
    visual = getattr(model, "visual", None) if model is not None else None
    if visual is None or getattr(visual, "kind", None) != "vertex":
        return None
    colors = np.asarray(visual.vertex_colors)
    if colors.shape != (len(model.input_vertices), 4):
        return None
    return colors.astype(np.uint8)


def _add_mesh(builder: _Builder, vertices, faces, model, binding=None, n_joints=0) -> int:
    """Add the mesh (one primitive); return the mesh index."""
    lib = builder.lib
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    attributes = {}
    attributes["POSITION"] = builder.accessor(
        vertices.astype(np.float32), "VEC3", FLOAT, target=ARRAY_BUFFER, minmax=True
    )
    normals = _vertex_normals(vertices, faces, model)
    attributes["NORMAL"] = builder.accessor(
        normals.astype(np.float32), "VEC3", FLOAT, target=ARRAY_BUFFER
    )
    same_vertices = model is not None and len(model.input_vertices) == len(vertices)
    if same_vertices and model.uv is not None:
        uv = np.array(model.uv, dtype=np.float64)
        uv[:, 1] = 1.0 - uv[:, 1]  # trimesh keeps OBJ's bottom-left origin; glTF's is top-left
        attributes["TEXCOORD_0"] = builder.accessor(
            uv.astype(np.float32), "VEC2", FLOAT, target=ARRAY_BUFFER
        )
    colors = _vertex_colors(model) if same_vertices else None
    if colors is not None:
        attributes["COLOR_0"] = builder.accessor(
            colors, "VEC4", UNSIGNED_BYTE, target=ARRAY_BUFFER, normalized=True
        )
    if binding is not None:
        joints, weights = _gltf_weights(binding, n_joints)
        component = UNSIGNED_BYTE if n_joints <= 256 else UNSIGNED_SHORT
        for s in range(joints.shape[1] // 4):
            attributes[f"JOINTS_{s}"] = builder.accessor(
                joints[:, 4 * s : 4 * s + 4], "VEC4", component, target=ARRAY_BUFFER
            )
            attributes[f"WEIGHTS_{s}"] = builder.accessor(
                weights[:, 4 * s : 4 * s + 4], "VEC4", FLOAT, target=ARRAY_BUFFER
            )
    index_type = UNSIGNED_SHORT if len(vertices) <= 65535 else UNSIGNED_INT
    indices = builder.accessor(
        faces.reshape(-1), "SCALAR", index_type, target=ELEMENT_ARRAY_BUFFER
    )
    material = _material(builder, model if same_vertices else None)
    builder.gltf.meshes.append(
        lib.Mesh(
            name="mesh",
            primitives=[
                lib.Primitive(
                    attributes=lib.Attributes(**attributes),
                    indices=indices,
                    material=material,
                    mode=4,
                )
            ],
        )
    )
    return len(builder.gltf.meshes) - 1


def _gltf_weights(binding, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """Joints and float32 weights as glTF wants them.

    Returns ``(n, 4k)`` joints and weights: each joint at most once per vertex (duplicates
    summed), slots sorted by decreasing weight, unused slots joint 0 weight 0, weights summing
    to 1 when added up in float32 or float64.
    """
    joints = np.asarray(binding.joints, dtype=np.int64)
    weights = np.asarray(binding.weights, dtype=np.float64)
    n = len(joints)
    if n_joints > 65536:
        raise InputError(f"glTF joints are 16-bit: {n_joints} joints is too many", "rig")
    if joints.size and (joints.min() < 0 or joints.max() >= n_joints):
        raise InputError(f"binding refers to joint {int(joints.max())} of {n_joints}", "rig")
    if (weights < 0).any() or not np.isfinite(weights).all():
        raise InputError("binding has negative or non-finite weights", "rig")
    # Merge duplicate joints within a vertex: sort by joint, sum runs.
    order = np.argsort(joints, axis=1, kind="stable")
    j_sorted = np.take_along_axis(joints, order, axis=1)
    w_sorted = np.take_along_axis(weights, order, axis=1)
    for s in range(1, joints.shape[1]):
        same = j_sorted[:, s] == j_sorted[:, s - 1]
        # move the earlier slot's weight into this one; the earlier becomes empty
        w_sorted[same, s] += w_sorted[same, s - 1]
        w_sorted[same, s - 1] = 0.0
    total = w_sorted.sum(axis=1)
    if (total <= 0).any():
        bad = int(np.flatnonzero(total <= 0)[0])
        raise InputError(f"vertex {bad} has no weight on any joint", "rig")
    w_sorted /= total[:, None]
    # Decreasing weight; ties by joint index, so the result is deterministic.
    order = _order_slots(j_sorted, w_sorted)
    j_out = np.take_along_axis(j_sorted, order, axis=1)
    w_out = np.take_along_axis(w_sorted, order, axis=1)
    width = max(4, -(-joints.shape[1] // 4) * 4)
    joints4 = np.zeros((n, width), dtype=np.int64)
    weights4 = np.zeros((n, width), dtype=np.float64)
    joints4[:, : j_out.shape[1]] = j_out
    weights4[:, : w_out.shape[1]] = w_out
    # Drop all-empty trailing sets of four.
    used = int((weights4 > 0).sum(axis=1).max(initial=1))
    width = max(4, -(-used // 4) * 4)
    joints4, weights4 = joints4[:, :width], weights4[:, :width]
    joints4[weights4 == 0] = 0
    return joints4, _exact_float32_weights(weights4)


def _order_slots(joints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per-row slot order by decreasing weight, then increasing joint."""
    # Combine into one sortable key per slot: weight descending dominates, joint breaks ties.
    n, s = joints.shape
    rows = np.repeat(np.arange(n), s)
    order = np.lexsort((joints.ravel(), -weights.ravel(), rows))
    return (order - rows * s).reshape(n, s)


def _exact_float32_weights(weights: np.ndarray) -> np.ndarray:
    """Round to float32 and put the rounding error on each row's largest weight."""
    w32 = weights.astype(np.float32)
    for _ in range(3):
        residual = 1.0 - w32.astype(np.float64).sum(axis=1)
        if not np.any(residual):
            break
        big = np.argmax(w32, axis=1)
        rows = np.arange(len(w32))
        w32[rows, big] = (w32[rows, big].astype(np.float64) + residual).astype(np.float32)
    return w32


def _limbs(skeleton) -> list[list[int]]:
    """Joints of each limb, top to bottom: from below the nearest branch (or root) to a leaf."""
    parents = np.asarray(skeleton.parents)
    children = skeleton.children
    limbs = []
    for leaf in range(len(parents)):
        if children[leaf] or parents[leaf] < 0:
            continue
        chain = [leaf]
        joint = leaf
        while True:
            parent = int(parents[joint])
            if parent < 0 or parents[parent] < 0 or len(children[parent]) >= 2:
                break
            chain.append(parent)
            joint = parent
        limbs.append(chain[::-1])
    return limbs


def _bend_axis(direction: np.ndarray) -> np.ndarray:
    """A unit axis perpendicular to ``direction`` (the world axis least along it, crossed)."""
    length = np.linalg.norm(direction)
    if length == 0:
        return np.array([1.0, 0.0, 0.0])
    direction = direction / length
    reference = np.eye(3)[int(np.argmin(np.abs(direction)))]
    axis = np.cross(reference, direction)
    return axis / np.linalg.norm(axis)


def demo_keyframes(skeleton) -> list[tuple[np.ndarray, dict[int, np.ndarray]]]:
    """The demo animation: per limb, key times and the quaternion keys of its joints.

    Limb *k* bends during ``[k, k + 1] * DEMO_SECONDS_PER_LIMB`` (straight, bent, straight), by
    ``DEMO_LIMB_DEGREES`` in all, spread evenly over its joints (at most ``DEMO_JOINT_DEGREES``
    each, so a one-joint limb turns by that), about an
    axis perpendicular to the limb.

    Returns
    -------
    list of (times (3,) float32, {joint: (3, 4) float32 xyzw quaternions})
    """
    positions = np.asarray(skeleton.positions, dtype=np.float64)
    parents = np.asarray(skeleton.parents)
    out = []
    for k, limb in enumerate(_limbs(skeleton)):
        base = int(parents[limb[0]])
        axis = _bend_axis(positions[limb[-1]] - positions[base])
        degrees = min(DEMO_LIMB_DEGREES / len(limb), DEMO_JOINT_DEGREES)
        half = math.radians(degrees) / 2.0
        bent = np.array([*(axis * math.sin(half)), math.cos(half)])
        bent /= np.linalg.norm(bent)
        identity = np.array([0.0, 0.0, 0.0, 1.0])
        keys = np.stack([identity, bent, identity]).astype(np.float32)
        times = (np.array([0.0, 0.5, 1.0]) + k) * DEMO_SECONDS_PER_LIMB
        out.append((times.astype(np.float32), {j: keys for j in limb}))
    return out


def _add_animation(builder: _Builder, skeleton, node_of_joint) -> None:
    lib = builder.lib
    samplers, channels = [], []
    for times, keys in demo_keyframes(skeleton):
        time_accessor = builder.accessor(times, "SCALAR", FLOAT, minmax=True)
        for joint, quaternions in keys.items():
            output = builder.accessor(quaternions, "VEC4", FLOAT)
            samplers.append(
                lib.AnimationSampler(input=time_accessor, output=output, interpolation="LINEAR")
            )
            channels.append(
                lib.AnimationChannel(
                    sampler=len(samplers) - 1,
                    target=lib.AnimationChannelTarget(node=node_of_joint[joint], path="rotation"),
                )
            )
    if channels:
        builder.gltf.animations.append(
            lib.Animation(name="demo", samplers=samplers, channels=channels)
        )


def _options_dict(options):
    if options is None:
        return None
    if dataclasses.is_dataclass(options):
        return dataclasses.asdict(options)
    return dict(options)


def glb_bytes(rig, *, animation: bool = True) -> bytes:
    """The skinned ``.glb`` of a rig, as bytes (see the module docstring for its content).

    Parameters
    ----------
    rig : Rig
        Model (``input_vertices (n, 3)``, ``input_faces (m, 3)``), skeleton (``j`` joints) and
        binding (``(n, S)``).
    animation : bool
        Add the ``demo`` animation that bends each limb in turn.

    Returns
    -------
    bytes
    """
    lib_builder = _Builder()
    lib = lib_builder.lib
    skeleton, binding, model = rig.skeleton, rig.binding, rig.model
    positions = np.asarray(skeleton.positions, dtype=np.float64)
    parents = np.asarray(skeleton.parents, dtype=np.int64)
    n_joints = len(parents)
    if n_joints == 0:
        raise InputError("the skeleton has no joints", "rig")
    if len(binding.joints) != len(model.input_vertices):
        raise InputError(
            f"binding has {len(binding.joints)} vertices but the mesh has "
            f"{len(model.input_vertices)}",
            "rig",
        )
    if parents[0] != -1 or (parents[1:] < 0).any() or (parents[1:] >= np.arange(1, n_joints)).any():
        raise InputError("skeleton parents must have the root first and parents before children", "rig")

    mesh = _add_mesh(
        lib_builder, model.input_vertices, model.input_faces, model, binding, n_joints
    )
    children = skeleton.children
    gltf = lib_builder.gltf
    names = _unique_names([str(n) for n in skeleton.names], n_joints)
    for j in range(n_joints):
        parent = int(parents[j])
        local = positions[j] - (positions[parent] if parent >= 0 else 0.0)
        gltf.nodes.append(
            lib.Node(
                name=names[j],
                translation=[float(v) for v in local.astype(np.float32)],
                children=list(children[j]) or None,
            )
        )
    mesh_name = "mesh" if "mesh" not in names else "forcerig_mesh"
    gltf.nodes.append(lib.Node(name=mesh_name, mesh=mesh, skin=0))
    mesh_node = n_joints
    inverse_bind = np.broadcast_to(np.eye(4), (n_joints, 4, 4)).copy()
    inverse_bind[:, :3, 3] = -positions
    # glTF matrices are column-major: the transpose of each, flattened row by row.
    ibm = np.ascontiguousarray(inverse_bind.transpose(0, 2, 1)).reshape(n_joints, 16)
    ibm_accessor = lib_builder.accessor(ibm.astype(np.float32), "MAT4", FLOAT)
    extras = {
        "forcerig": json_safe(
            {
                "version": _generator(),
                "binding": getattr(binding, "method", None),
                "joints_per_vertex": int(np.asarray(binding.joints).shape[1]),
                "surface_distance": _finite_list(skeleton.surface_distance),
                "force": _finite_list(skeleton.force),
                "edges": np.asarray(skeleton.edges, dtype=np.int64).reshape(-1, 2).tolist(),
                "options": _options_dict(getattr(rig, "options", None)),
                "source": os.path.basename(str(getattr(model, "source", ""))),
            }
        )
    }
    gltf.skins.append(
        lib.Skin(
            name="forcerig",
            inverseBindMatrices=ibm_accessor,
            skeleton=0,
            joints=list(range(n_joints)),
            extras=extras,
        )
    )
    if animation:
        _add_animation(lib_builder, skeleton, list(range(n_joints)))
    gltf.scenes.append(lib.Scene(name="forcerig", nodes=[0, mesh_node]))
    return lib_builder.finish()


def _unique_names(names: list[str], n: int) -> list[str]:
    out, seen = [], set()
    for i in range(n):
        name = names[i] if i < len(names) and names[i] else f"joint_{i:02d}"
        base, k = name, 1
        while name in seen:
            name = f"{base}.{k}"
            k += 1
        seen.add(name)
        out.append(name)
    return out


def write_glb(rig, path, *, animation: bool = True) -> None:
    """Write a rig as a skinned, animated glTF binary, atomically.

    Parameters
    ----------
    rig : Rig
        The rig to write.
    path : str or os.PathLike
        Destination ``.glb``. Written to a temporary file in the same folder, then renamed:
        an error midway leaves no file (and an existing file untouched).
    animation : bool
        Include the ``demo`` animation that bends each limb in turn.
    """
    atomic_write(path, _lazy(lambda: glb_bytes(rig, animation=animation)))


def _lazy(make):
    # A generator, so that building the bytes happens inside atomic_write.
    yield make()


def static_glb_bytes(vertices, faces, model=None) -> bytes:
    """A plain (unskinned) ``.glb`` of one mesh: positions, normals, and the model's material.

    Parameters
    ----------
    vertices : (n, 3) array_like
    faces : (m, 3) array_like of int
    model : Model, optional
        Where its ``input_vertices`` has ``n`` rows, its UVs, colours and material are kept.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    builder = _Builder()
    mesh = _add_mesh(builder, vertices, faces, model)
    builder.gltf.nodes.append(builder.lib.Node(name="mesh", mesh=mesh))
    builder.gltf.scenes.append(builder.lib.Scene(nodes=[0]))
    return builder.finish()


# ---------------------------------------------------------------------------------------------
# Reading


_LISTS = frozenset(
    "nodes meshes skins accessors bufferViews materials textures images samplers primitives "
    "children joints animations scenes".split()
)


class _Json:
    """Attribute access to a glTF JSON object: missing properties read as None (or [])."""

    __slots__ = ("_data",)

    def __init__(self, data: dict):
        self._data = data

    def __getattr__(self, name):
        value = self._data.get(name)
        if name == "extras":
            return value
        if value is None and name in _LISTS:
            return []
        return _wrap(value)


def _wrap(value):
    if isinstance(value, dict):
        return _Json(value)
    if isinstance(value, list) and any(isinstance(v, dict) for v in value):
        return [_wrap(v) for v in value]
    return value


def _parse_glb(data: bytes, source: str):
    """The JSON (as :class:`_Json`) and binary chunk of a GLB file.

    Parsed with the standard ``json`` module rather than pygltflib's dataclass decoding, which
    takes about a second per file with a few hundred accessors.
    """
    if len(data) < 20 or data[:4] != b"glTF":
        raise InputError("not a glTF 2.0 binary (.glb) file", source)
    version, length = struct.unpack("<II", data[4:12])
    if version != 2:
        raise InputError(f"glTF version {version}; forcerig reads glTF 2.0", source)
    if length > len(data):
        raise InputError(f"truncated: the header says {length} bytes, the file has {len(data)}", source)
    document, blob = None, b""
    offset = 12
    while offset + 8 <= length:
        chunk_length, chunk_type = struct.unpack("<II", data[offset : offset + 8])
        chunk = data[offset + 8 : offset + 8 + chunk_length]
        if len(chunk) != chunk_length:
            raise InputError("truncated chunk", source)
        if chunk_type == 0x4E4F534A and document is None:
            try:
                document = json.loads(chunk.decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise InputError(f"bad JSON chunk ({exc})", source) from None
        elif chunk_type == 0x004E4942 and not blob:
            blob = bytes(chunk)
        offset += 8 + chunk_length + (-chunk_length % 4)
    if not isinstance(document, dict):
        raise InputError("has no JSON chunk", source)
    return _Json(document), blob


def _read_accessor(gltf, blob: bytes, index: int) -> np.ndarray:
    """Decode an accessor into ``(count, width)`` (or ``(count,)`` for scalars) numbers."""
    accessor = gltf.accessors[index]
    width = _TYPE_SIZE[accessor.type]
    dtype = np.dtype(_COMPONENT_DTYPE[accessor.componentType]).newbyteorder("<")
    count = accessor.count
    if accessor.bufferView is None:
        out = np.zeros((count, width), dtype=dtype)
    else:
        view = gltf.bufferViews[accessor.bufferView]
        start = (view.byteOffset or 0) + (accessor.byteOffset or 0)
        element = dtype.itemsize * width
        stride = view.byteStride or element
        end = start + stride * (count - 1) + element if count else start
        if end > len(blob) or end - (view.byteOffset or 0) > view.byteLength:
            raise ValueError(f"accessor {index} runs past its buffer")
        raw = np.frombuffer(blob, dtype=np.uint8, count=end - start, offset=start)
        if stride == element:
            out = raw.view(dtype).reshape(count, width)
        else:
            padded = np.zeros(stride * count, dtype=np.uint8)
            padded[: len(raw)] = raw
            out = padded.reshape(count, stride)[:, :element].copy().view(dtype).reshape(count, width)
    if accessor.sparse is not None:
        raise ValueError(f"accessor {index} is sparse; forcerig does not read sparse accessors")
    out = out.astype(np.float64 if dtype.kind == "f" or accessor.normalized else np.int64)
    if accessor.normalized and dtype.kind in "ui":
        out = out / float(np.iinfo(dtype).max)
    return out[:, 0] if width == 1 else out


def read_glb(path):
    """Read a skinned ``.glb`` (ours, or any with one skinned mesh) back into a :class:`Rig`.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Rig
        ``field`` is None. The skeleton's joints are the skin's joints (bind positions from the
        inverse bind matrices), parents before children; surface distances, forces, graph edges
        and options come from our ``extras`` (NaN, the bones and the defaults for other files).

    Raises
    ------
    InputError
        The file is missing, not a glTF binary, or has no skinned mesh.
    """
    from ..model import load
    from ..pipeline import Rig
    from ..skeleton import Skeleton
    from ..skinning import Binding

    from ..formats import read_bytes

    source = os.fspath(path)
    if not os.path.exists(source):
        raise InputError("no such file", source)
    data = read_bytes(source, source)  # a folder, no permission: an InputError saying so
    gltf, blob = _parse_glb(data, source)
    try:
        return _rig_from_gltf(gltf, blob, source, load, Rig, Skeleton, Binding)
    except InputError:
        raise
    except (ValueError, IndexError, KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"malformed glTF ({type(exc).__name__}: {exc})", source) from None


def _rig_from_gltf(gltf, blob, source, load, Rig, Skeleton, Binding):
    skinned = [n for n in gltf.nodes if n.mesh is not None and n.skin is not None]
    if not skinned:
        raise InputError("has no skinned mesh (no node with both a mesh and a skin)", source)
    node = skinned[0]
    skin = gltf.skins[node.skin]
    mesh = gltf.meshes[node.mesh]
    joint_nodes = list(skin.joints)
    n_joints = len(joint_nodes)
    if n_joints == 0:
        raise InputError("the skin has no joints", source)

    # Geometry: all triangle primitives, concatenated.
    vertices, faces, uvs, joints, weights = [], [], [], [], []
    offset = 0
    for primitive in mesh.primitives:
        if primitive.mode not in (None, 4):
            continue
        attrs = primitive.attributes
        position = _read_accessor(gltf, blob, attrs.POSITION)
        count = len(position)
        if primitive.indices is not None:
            index = _read_accessor(gltf, blob, primitive.indices).astype(np.int64)
        else:
            index = np.arange(count)
        faces.append(index.reshape(-1, 3) + offset)
        vertices.append(position)
        uvs.append(_read_accessor(gltf, blob, attrs.TEXCOORD_0) if attrs.TEXCOORD_0 is not None else None)
        sets_j, sets_w = [], []
        s = 0
        while getattr(attrs, f"JOINTS_{s}", None) is not None:
            sets_j.append(_read_accessor(gltf, blob, getattr(attrs, f"JOINTS_{s}")).astype(np.int64))
            sets_w.append(_read_accessor(gltf, blob, getattr(attrs, f"WEIGHTS_{s}")))
            s += 1
        if not sets_j:
            raise InputError("the skinned mesh has no JOINTS_0/WEIGHTS_0", source)
        joints.append(np.concatenate(sets_j, axis=1))
        weights.append(np.concatenate(sets_w, axis=1))
        offset += count
    if not vertices:
        raise InputError("the skinned mesh has no triangles", source)
    width = max(j.shape[1] for j in joints)
    joints = np.concatenate([np.pad(j, ((0, 0), (0, width - j.shape[1]))) for j in joints])
    weights = np.concatenate([np.pad(w, ((0, 0), (0, width - w.shape[1]))) for w in weights])
    vertices = np.concatenate(vertices)
    faces = np.concatenate(faces)
    uv = None
    if all(u is not None for u in uvs):
        uv = np.concatenate(uvs)
        uv[:, 1] = 1.0 - uv[:, 1]

    # Skeleton: bind positions from the inverse bind matrices (identity when absent).
    if skin.inverseBindMatrices is not None:
        ibm = _read_accessor(gltf, blob, skin.inverseBindMatrices).reshape(n_joints, 4, 4)
        bind = np.linalg.inv(ibm.transpose(0, 2, 1))
    else:
        bind = np.broadcast_to(np.eye(4), (n_joints, 4, 4))
    file_positions = bind[:, :3, 3]
    slot_of_node = {node_index: k for k, node_index in enumerate(joint_nodes)}
    file_parents = np.full(n_joints, -1, dtype=np.int64)
    for k, node_index in enumerate(joint_nodes):
        for child in gltf.nodes[node_index].children or []:
            if child in slot_of_node:
                file_parents[slot_of_node[child]] = k
    roots = np.flatnonzero(file_parents < 0)
    if len(roots) != 1:
        raise InputError(f"the skin's joints form {len(roots)} trees; forcerig needs one", source)
    order, parents = parents_first(file_parents)
    new_index = np.empty(n_joints, dtype=np.int64)
    new_index[order] = np.arange(n_joints)
    names = _unique_names([gltf.nodes[joint_nodes[k]].name or "" for k in order], n_joints)

    extras = (skin.extras or {}).get("forcerig", {}) if isinstance(skin.extras, dict) else {}
    ours = bool(extras) and np.array_equal(order, np.arange(n_joints))

    def _floats(key):
        values = extras.get(key) if ours else None
        if not isinstance(values, list) or len(values) != n_joints:
            return np.full(n_joints, np.nan)
        return np.array([np.nan if v is None else float(v) for v in values])

    bones = np.stack([parents[1:], np.arange(1, n_joints)], axis=1) if n_joints > 1 else np.zeros((0, 2), np.int64)
    edges = np.sort(bones, axis=1)
    if ours and isinstance(extras.get("edges"), list):
        candidate = np.array(extras["edges"], dtype=np.int64).reshape(-1, 2)
        if len(candidate) == 0 or (candidate.min() >= 0 and candidate.max() < n_joints):
            edges = candidate
    skeleton = Skeleton(
        positions=file_positions[order].copy(),
        parents=parents.astype(np.int64),
        names=tuple(names),
        surface_distance=_floats("surface_distance"),
        force=_floats("force"),
        edges=edges.astype(np.int64),
    )

    # Binding: file joint slots to skeleton indices, rows normalised in float64.
    if joints.size and (joints.min() < 0 or joints.max() >= n_joints):
        raise InputError(f"JOINTS_0 refers to joint {int(joints.max())} of {n_joints}", source)
    weights = np.where(weights > 0, weights, 0.0)
    total = weights.sum(axis=1)
    if (total <= 0).any():
        raise InputError(f"vertex {int(np.flatnonzero(total <= 0)[0])} has no weight", source)
    weights = weights / total[:, None]
    joints = np.where(weights > 0, new_index[joints], 0)
    per_vertex = extras.get("joints_per_vertex") if ours else None
    if isinstance(per_vertex, int) and 0 < per_vertex < joints.shape[1]:
        if not (weights[:, per_vertex:] > 0).any():
            joints, weights = joints[:, :per_vertex], weights[:, :per_vertex]
    binding = Binding(
        joints=joints.astype(np.int64),
        weights=weights,
        method=str(extras.get("binding") or "gltf") if ours else "gltf",
    )

    model = load((vertices, faces), source=source)
    if uv is not None:
        model = dataclasses.replace(model, uv=_readonly(uv), visual=_visual(gltf, blob, mesh, uv))
    options = _options(extras.get("options") if ours else None)
    return Rig(model=model, skeleton=skeleton, binding=binding, options=options, field=None)


def _readonly(array):
    array = np.ascontiguousarray(array)
    array.setflags(write=False)
    return array


def _visual(gltf, blob, mesh, uv):
    """A trimesh TextureVisuals with the first primitive's base colour texture, if any."""
    try:
        import trimesh
        from PIL import Image
    except ImportError:  # pragma: no cover
        return None
    primitive = mesh.primitives[0]
    if primitive.material is None:
        return None
    material = gltf.materials[primitive.material]
    pbr = material.pbrMetallicRoughness
    image = None
    if pbr is not None and pbr.baseColorTexture is not None:
        texture = gltf.textures[pbr.baseColorTexture.index]
        source = gltf.images[texture.source] if texture.source is not None else None
        if source is not None and source.bufferView is not None:
            view = gltf.bufferViews[source.bufferView]
            start = view.byteOffset or 0
            data = blob[start : start + view.byteLength]
            try:
                image = Image.open(io.BytesIO(data))
                image.load()
            except Exception:  # an unreadable image: keep geometry and UVs
                image = None
    factor = None
    if pbr is not None and pbr.baseColorFactor is not None:
        factor = np.round(np.asarray(pbr.baseColorFactor, float) * 255).astype(np.uint8)
    pbr_material = trimesh.visual.material.PBRMaterial(
        name=material.name,
        baseColorFactor=factor,
        baseColorTexture=image,
        metallicFactor=None if pbr is None else pbr.metallicFactor,
        roughnessFactor=None if pbr is None else pbr.roughnessFactor,
        doubleSided=bool(material.doubleSided),
    )
    return trimesh.visual.TextureVisuals(uv=uv, material=pbr_material)


def _options(data):
    from ..pipeline import RigOptions
    from ..skeleton import SkeletonOptions

    if not isinstance(data, dict):
        return RigOptions()
    known = {f.name for f in dataclasses.fields(RigOptions)}
    kwargs = {k: v for k, v in data.items() if k in known and k != "skeleton"}
    if isinstance(data.get("skeleton"), dict):
        sk_known = {f.name for f in dataclasses.fields(SkeletonOptions)}
        try:
            kwargs["skeleton"] = SkeletonOptions(
                **{k: (tuple(v) if isinstance(v, list) else v) for k, v in data["skeleton"].items() if k in sk_known}
            )
        except (TypeError, ValueError):
            pass
    try:
        return RigOptions(**kwargs)
    except (TypeError, ValueError):
        return RigOptions()
