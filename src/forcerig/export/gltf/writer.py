"""Writing a rig as a skinned, animated glTF 2.0 binary (``.glb``), with pygltflib.

The content of the file is described in :mod:`forcerig.export.gltf`; :mod:`.reader` reads it
back. The output depends only on the rig: the same rig gives the same bytes.
"""

from __future__ import annotations

import io
import math
import os

import numpy as np

from ...core.errors import InputError
from ...core.jsonable import finite_floats, json_safe, options_to_dict
from ...io.atomic import atomic_write
from ...io.glb import COMPONENT_DTYPE, TYPE_WIDTH, unique_names

FLOAT = 5126
UNSIGNED_BYTE = 5121
UNSIGNED_SHORT = 5123
UNSIGNED_INT = 5125
ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963

#: Seconds each limb takes to bend and straighten in the demo animation.
DEMO_SECONDS_PER_LIMB = 1.0
#: Total bend of one limb in the demo animation, spread over its joints.
DEMO_LIMB_DEGREES = 45.0
#: Largest rotation of one joint in the demo animation.
DEMO_JOINT_DEGREES = 30.0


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
        array = np.ascontiguousarray(array, dtype=COMPONENT_DTYPE[component])
        width = TYPE_WIDTH[kind]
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
    from ... import __version__

    return f"forcerig {__version__}"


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
    names = unique_names([str(n) for n in skeleton.names], n_joints)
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
                "surface_distance": finite_floats(skeleton.surface_distance),
                "force": finite_floats(skeleton.force),
                "edges": np.asarray(skeleton.edges, dtype=np.int64).reshape(-1, 2).tolist(),
                "options": options_to_dict(getattr(rig, "options", None)),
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
