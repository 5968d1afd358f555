"""Reading a skinned glTF binary (``.glb``) back into a :class:`~forcerig.Rig`.

Ours come back whole (skeleton, binding, options, the force-field values kept in the skin's
``extras.forcerig``); any other file with one skinned mesh whose joints form one tree comes
back with its joints, bind pose and weights. Artists' files with several skins or joint forests
are read by :func:`forcerig.evaluate.read_reference_glb`; both decode the file with
:mod:`forcerig.io.glb`.
"""

from __future__ import annotations

import dataclasses
import io
import os

import numpy as np

from ...core.errors import InputError
from ...core.jsonable import options_from_dict
from ...core.tree import parents_first
from ...io.glb import parse_glb, read_accessor, unique_names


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
    from ...io.formats import read_bytes
    from ...io.model import load
    from ...core.results import Binding, Rig, Skeleton

    source = os.fspath(path)
    if not os.path.exists(source):
        raise InputError("no such file", source)
    data = read_bytes(source, source)  # a folder, no permission: an InputError saying so
    gltf, blob = parse_glb(data, source)
    try:
        return _rig_from_gltf(gltf, blob, source, load, Rig, Skeleton, Binding)
    except InputError:
        raise
    except (ValueError, IndexError, KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"malformed glTF ({type(exc).__name__}: {exc})", source) from None


def _rig_from_gltf(gltf, blob, source, load, Rig, Skeleton, Binding):
    nodes = gltf.get("nodes") or []
    skinned = [n for n in nodes if n.get("mesh") is not None and n.get("skin") is not None]
    if not skinned:
        raise InputError("has no skinned mesh (no node with both a mesh and a skin)", source)
    node = skinned[0]
    skin = gltf["skins"][node["skin"]]
    mesh = gltf["meshes"][node["mesh"]]
    joint_nodes = list(skin.get("joints") or [])
    n_joints = len(joint_nodes)
    if n_joints == 0:
        raise InputError("the skin has no joints", source)

    # Geometry: all triangle primitives, concatenated.
    vertices, faces, uvs, joints, weights = [], [], [], [], []
    offset = 0
    for primitive in mesh.get("primitives") or []:
        if primitive.get("mode") not in (None, 4):
            continue
        attrs = primitive["attributes"]
        position = read_accessor(gltf, blob, attrs["POSITION"])
        count = len(position)
        if primitive.get("indices") is not None:
            index = read_accessor(gltf, blob, primitive["indices"]).astype(np.int64)
        else:
            index = np.arange(count)
        faces.append(index.reshape(-1, 3) + offset)
        vertices.append(position)
        uvs.append(read_accessor(gltf, blob, attrs["TEXCOORD_0"]) if attrs.get("TEXCOORD_0") is not None
                   else None)
        sets_j, sets_w = [], []
        s = 0
        while attrs.get(f"JOINTS_{s}") is not None:
            sets_j.append(read_accessor(gltf, blob, attrs[f"JOINTS_{s}"]).astype(np.int64))
            sets_w.append(read_accessor(gltf, blob, attrs[f"WEIGHTS_{s}"]))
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
    if skin.get("inverseBindMatrices") is not None:
        ibm = read_accessor(gltf, blob, skin["inverseBindMatrices"]).reshape(n_joints, 4, 4)
        bind = np.linalg.inv(ibm.transpose(0, 2, 1))
    else:
        bind = np.broadcast_to(np.eye(4), (n_joints, 4, 4))
    file_positions = bind[:, :3, 3]
    slot_of_node = {node_index: k for k, node_index in enumerate(joint_nodes)}
    file_parents = np.full(n_joints, -1, dtype=np.int64)
    for k, node_index in enumerate(joint_nodes):
        for child in nodes[node_index].get("children") or []:
            if child in slot_of_node:
                file_parents[slot_of_node[child]] = k
    roots = np.flatnonzero(file_parents < 0)
    if len(roots) != 1:
        raise InputError(f"the skin's joints form {len(roots)} trees; forcerig needs one", source)
    order, parents = parents_first(file_parents)
    new_index = np.empty(n_joints, dtype=np.int64)
    new_index[order] = np.arange(n_joints)
    names = unique_names([nodes[joint_nodes[k]].get("name") or "" for k in order], n_joints)

    extras = skin.get("extras")
    extras = extras.get("forcerig", {}) if isinstance(extras, dict) else {}
    extras = extras if isinstance(extras, dict) else {}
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
    options = options_from_dict(extras.get("options") if ours else None)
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
    primitive = mesh["primitives"][0]
    if primitive.get("material") is None:
        return None
    material = gltf["materials"][primitive["material"]]
    pbr = material.get("pbrMetallicRoughness")
    image = None
    if pbr is not None and pbr.get("baseColorTexture") is not None:
        texture = gltf["textures"][pbr["baseColorTexture"]["index"]]
        source = gltf["images"][texture["source"]] if texture.get("source") is not None else None
        if source is not None and source.get("bufferView") is not None:
            view = gltf["bufferViews"][source["bufferView"]]
            start = view.get("byteOffset") or 0
            data = blob[start : start + view["byteLength"]]
            try:
                image = Image.open(io.BytesIO(data))
                image.load()
            except Exception:  # an unreadable image: keep geometry and UVs
                image = None
    factor = None
    if pbr is not None and pbr.get("baseColorFactor") is not None:
        factor = np.round(np.asarray(pbr["baseColorFactor"], float) * 255).astype(np.uint8)
    pbr_material = trimesh.visual.material.PBRMaterial(
        name=material.get("name"),
        baseColorFactor=factor,
        baseColorTexture=image,
        metallicFactor=None if pbr is None else pbr.get("metallicFactor"),
        roughnessFactor=None if pbr is None else pbr.get("roughnessFactor"),
        doubleSided=bool(material.get("doubleSided")),
    )
    return trimesh.visual.TextureVisuals(uv=uv, material=pbr_material)
