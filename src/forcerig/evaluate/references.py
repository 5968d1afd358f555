"""References to measure against: from any rig, from rig files, and from artists' skinned
glTF binaries (their joints, bind pose and weights)."""

from __future__ import annotations

import os

import numpy as np

from .skin import depth_order, normalize_weights
from ..core.errors import InputError
from ..core.results import Binding, Rig, Skeleton
from ..export.gltf import node_matrix, parse_glb, read_accessor, read_glb
from ..export.rignet import read_rignet
from ..io.compressed import decompress_gltf
from ..io.formats import read_bytes
from ..io.model import load
from ..io.reference import JOINTS_SUFFIX, MESH_SUFFIX, Reference, SKIN_SUFFIX, read_reference
from ..motion import posing


def reference_from_rig(rig, *, name: str | None = None, model_path: str | None = None):
    """A :class:`forcerig.io.reference.Reference` from a rig read from a file.

    As for the shared data, only the deforming joints count: those with a weight above zero
    on some vertex. Every other joint (helper roots, IK and pole targets) is dropped and its
    children re-linked to their nearest deforming ancestor; the weights are renormalised over
    the deforming joints.

    Parameters
    ----------
    rig : Rig
        E.g. from :func:`forcerig.export.gltf.read_glb` or a RigNet rig file.
    name : str, optional
        Default: the file name of ``rig.model.source`` without its suffix.
    model_path : str, optional
        Recorded as the reference's ``model_path``; default ``rig.model.source``. Evaluate
        against ``rig.model`` itself: a ``.glb``'s vertex order as read by
        :func:`forcerig.load` may differ from the skin's.

    Returns
    -------
    Reference
    """
    skeleton = rig.skeleton
    n = skeleton.n_joints
    weights = rig.binding.dense(n)
    deforming = weights.max(axis=0) > 0
    if not deforming.any():
        raise ValueError("no joint carries any weight")
    parents = np.asarray(skeleton.parents, dtype=np.int64)
    linked = parents.copy()
    for _ in range(n):
        climb = (linked >= 0) & ~deforming[np.maximum(linked, 0)]
        if not climb.any():
            break
        linked[climb] = parents[linked[climb]]
    keep = depth_order(np.where(deforming, linked, -1))
    keep = keep[deforming[keep]]
    new_index = np.full(n, -1, dtype=np.int64)
    new_index[keep] = np.arange(len(keep))
    new_parents = np.where(linked[keep] >= 0, new_index[np.maximum(linked[keep], 0)], -1)
    child = np.flatnonzero(new_parents >= 0)
    edges = np.sort(np.stack([new_parents[child], child], axis=1), axis=1).reshape(-1, 2)
    names = tuple(skeleton.names[i] for i in keep)
    w = normalize_weights(weights[:, keep])
    source = getattr(rig.model, "source", "") or ""
    reduced = Skeleton(
        positions=np.asarray(skeleton.positions, dtype=np.float64)[keep],
        parents=new_parents.astype(np.int64),
        names=names,
        surface_distance=np.asarray(skeleton.surface_distance, dtype=np.float64)[keep],
        force=np.asarray(skeleton.force, dtype=np.float64)[keep],
        edges=edges.astype(np.int64),
    )
    return Reference(
        name=name or os.path.basename(source).split(".")[0],
        model_path=model_path or source,
        skeleton=reduced,
        weights=w,
        names=names,
        joint_index=keep.astype(np.int64),
    )


def _default_mesh(path: str):
    """RigNet's layout: the mesh of ``NAME_rig.txt`` is ``NAME.obj`` beside it."""
    if path.endswith("_rig.txt"):
        candidate = path[: -len("_rig.txt")] + ".obj"
        if os.path.isfile(candidate):
            return candidate
    return None


def read_rig_file(path, *, mesh=None):
    """Read a rig from a file: a skinned ``.glb`` or RigNet rig text with its mesh.

    Parameters
    ----------
    path : str or os.PathLike
        ``.glb`` (:func:`forcerig.export.gltf.read_glb`) or RigNet ``.txt``
        (:func:`forcerig.export.rignet.read_rignet`).
    mesh : Model or path, optional
        The mesh of a RigNet file (which holds none), its ``skin`` lines indexing the mesh's
        vertices in file order; default ``NAME.obj`` beside ``NAME_rig.txt``.

    Returns
    -------
    Rig

    Raises
    ------
    InputError
        Unknown suffix, unreadable file, a RigNet file without a mesh, or skin lines that do not
        fit the mesh's vertices.
    """
    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    if suffix == ".glb":
        return read_glb(path)
    if suffix == ".txt":
        mesh = mesh if mesh is not None else _default_mesh(path)
        if mesh is None:
            raise InputError("a RigNet rig file holds no mesh: give the mesh too", path)
        model = load(mesh)
        skeleton, binding = read_rignet(path)
        if len(binding.joints) != len(model.input_vertices):
            raise InputError(f"has skin weights for {len(binding.joints)} vertices but the mesh "
                             f"has {len(model.input_vertices)}", path)
        return Rig(model=model, skeleton=skeleton, binding=binding)
    raise InputError(f"cannot read a rig from a {suffix or 'suffix-less'} file; use .glb or "
                     "RigNet .txt", path)


def read_reference_file(path, *, mesh=None):
    """Read a reference rig: a shared-data triple, a skinned ``.glb`` or RigNet rig text.

    Parameters
    ----------
    path : str or os.PathLike
        ``NAME.joints.json`` (or ``NAME.bind.obj`` / ``NAME.skin.npz``) of a folder laid out
        like the shared rigged data, a skinned ``.glb`` (:func:`read_reference_glb`), or a
        RigNet ``.txt``.
    mesh : Model or path, optional
        The mesh of a RigNet rig file.

    Returns
    -------
    reference : Reference
        Deforming joints only (:func:`reference_from_rig`).
    model : Model
        The mesh, vertices in the order of ``reference.weights``' rows.
    """
    path = os.fspath(path)
    for suffix in (JOINTS_SUFFIX, MESH_SUFFIX, SKIN_SUFFIX):
        if path.endswith(suffix):
            reference = read_reference(os.path.dirname(path) or ".",
                                       os.path.basename(path)[: -len(suffix)])
            return reference, load(reference.model_path)
    if path.lower().endswith(".glb"):
        return read_reference_glb(path)
    rig = read_rig_file(path, mesh=mesh)
    return reference_from_rig(rig, model_path=path), rig.model


def read_reference_glb(path, *, pose: str = "bind"):
    """An artist's rig from a skinned glTF binary, in its bind pose or the scene's rest pose.

    Unlike :func:`forcerig.export.gltf.read_glb` (made for our own files) this takes what
    artists' files hold: several skinned meshes, skins sharing joints, joints forming a forest,
    helper and IK joints, and mesh nodes turned into place (FBX conversions). Joints are
    parented to their nearest joint ancestor, and only joints carrying weight are kept
    (:func:`reference_from_rig`). Mesh and joints are put in the frame the scene is displayed
    in:

    ``bind``
        Each skinned mesh as it is bound, placed by its node: vertices ``M v`` and joints at
        the translation of ``M IBM_k^-1`` (``M`` the mesh node's global transform, ``IBM_k``
        the joint's inverse bind matrix; the first skin naming a joint places it).
    ``rest``
        The scene's rest pose: vertices deformed by linear blend skinning
        (:func:`forcerig.motion.posing.skin`), ``sum_k w_k G_k IBM_k v`` (``G_k`` the joint's global transform), joints at the
        translation of ``G_k``. For files whose inverse bind matrices do not fit their
        skeleton.

    The two agree when the rest pose is the bind pose.

    Parameters
    ----------
    path : str or os.PathLike
    pose : {"bind", "rest"}

    Returns
    -------
    reference : Reference
    model : Model
        The rest-pose mesh, vertices in the order of ``reference.weights``' rows: every
        skinned primitive's, in node then primitive order.

    Raises
    ------
    InputError
        Not a glTF binary, no skinned mesh, or a malformed file.
    """
    source = os.fspath(path)
    if pose not in ("bind", "rest"):
        raise ValueError(f"pose must be 'bind' or 'rest', got {pose!r}")
    data = read_bytes(source, source, what="glTF binary")
    try:
        document, blob = parse_glb(data, source)
        # An artist's rig exported with Draco or meshopt geometry: read as plain buffers.
        document, blob = decompress_gltf(document, blob, os.path.dirname(os.path.abspath(
            source)), source)
        nodes = document.get("nodes", [])
        parent_of = np.full(len(nodes), -1, dtype=np.int64)
        for i, node in enumerate(nodes):
            for child in node.get("children", []):
                parent_of[child] = i
        local = [node_matrix(node) for node in nodes]
        world: list = [None] * len(nodes)

        def global_of(i):
            if world[i] is None:
                p = parent_of[i]
                world[i] = local[i] if p < 0 else global_of(p) @ local[i]
            return world[i]

        skinned = [i for i, n in enumerate(nodes) if "mesh" in n and "skin" in n]
        if not skinned:
            raise InputError("has no skinned mesh (no node with both a mesh and a skin)", source)
        joint_nodes: list[int] = []
        slot_of: dict[int, int] = {}
        for i in skinned:
            for j in document["skins"][nodes[i]["skin"]]["joints"]:
                if j not in slot_of:
                    slot_of[j] = len(joint_nodes)
                    joint_nodes.append(j)
        vertices, faces, rows, offset = [], [], [], 0
        placed: dict[int, np.ndarray] = {}
        for i in skinned:
            skin = document["skins"][nodes[i]["skin"]]
            n_skin = len(skin["joints"])
            if "inverseBindMatrices" in skin:
                ibm = read_accessor(document, blob, skin["inverseBindMatrices"])
                ibm = ibm.reshape(n_skin, 4, 4).transpose(0, 2, 1)
            else:
                ibm = np.broadcast_to(np.eye(4), (n_skin, 4, 4))
            skinning = np.stack([global_of(j) for j in skin["joints"]]) @ ibm
            mesh_world = global_of(i)
            for j, matrix in zip(skin["joints"], ibm):
                placed.setdefault(slot_of[j], (mesh_world @ np.linalg.inv(matrix))[:3, 3])
            to_slot = np.array([slot_of[j] for j in skin["joints"]], dtype=np.int64)
            for primitive in document["meshes"][nodes[i]["mesh"]]["primitives"]:
                if primitive.get("mode", 4) != 4:
                    continue
                attributes = primitive["attributes"]
                position = read_accessor(document, blob, attributes["POSITION"])
                index = (read_accessor(document, blob, primitive["indices"]).astype(np.int64).ravel()
                         if "indices" in primitive else np.arange(len(position)))
                sets = []
                s = 0
                while f"JOINTS_{s}" in attributes:
                    sets.append((read_accessor(document, blob, attributes[f"JOINTS_{s}"]),
                                 read_accessor(document, blob, attributes[f"WEIGHTS_{s}"])))
                    s += 1
                if not sets:
                    continue
                joints = np.concatenate([j for j, _ in sets], axis=1).astype(np.int64)
                weights = np.concatenate([w for _, w in sets], axis=1)
                weights = np.where(weights > 0, weights, 0.0)
                dense = np.zeros((len(position), len(joint_nodes)))
                r = np.repeat(np.arange(len(position)), joints.shape[1])
                np.add.at(dense, (r, to_slot[joints.ravel()]), weights.ravel())
                homogeneous = np.concatenate([position, np.ones((len(position), 1))], axis=1)
                if pose == "rest":
                    total = weights.sum(axis=1, keepdims=True)
                    w = np.divide(weights, total, out=np.zeros_like(weights), where=total > 0)
                    vertices.append(posing.skin(position, Binding(joints, w, "gltf"), skinning))
                else:
                    vertices.append((homogeneous @ mesh_world.T)[:, :3])
                faces.append(index.reshape(-1, 3) + offset)
                rows.append(dense)
                offset += len(position)
        if not vertices:
            raise InputError("has no skinned triangles with JOINTS_0/WEIGHTS_0", source)
        if pose == "rest":
            positions = np.stack([global_of(j)[:3, 3] for j in joint_nodes])
        else:
            positions = np.stack([placed[k] for k in range(len(joint_nodes))])
        parents = np.full(len(joint_nodes), -1, dtype=np.int64)
        for k, j in enumerate(joint_nodes):
            p = parent_of[j]
            while p >= 0 and p not in slot_of:
                p = parent_of[p]
            if p >= 0:
                parents[k] = slot_of[int(p)]
        names = tuple(nodes[j].get("name") or f"joint_{k}" for k, j in enumerate(joint_nodes))
    except InputError:
        raise
    except (KeyError, IndexError, ValueError, TypeError, UnicodeDecodeError) as exc:
        raise InputError(f"malformed glTF ({type(exc).__name__}: {exc})", source) from None

    dense = np.concatenate(rows)
    n = len(joint_nodes)
    order = depth_order(parents)
    new_index = np.empty(n, dtype=np.int64)
    new_index[order] = np.arange(n)
    parents = np.where(parents[order] >= 0, new_index[np.maximum(parents[order], 0)], -1)
    child = np.flatnonzero(parents >= 0)
    skeleton = Skeleton(positions=positions[order], parents=parents,
                        names=tuple(names[k] for k in order),
                        surface_distance=np.full(n, np.nan), force=np.full(n, np.nan),
                        edges=np.sort(np.stack([parents[child], child], axis=1), axis=1))
    model = load((np.concatenate(vertices), np.concatenate(faces)), source=source)
    dense = dense[:, order]
    binding = Binding(np.tile(np.arange(n), (len(dense), 1)), normalize_weights(dense), "gltf")
    rig = Rig(model=model, skeleton=skeleton, binding=binding)
    name = os.path.basename(source).rsplit(".", 1)[0]
    return reference_from_rig(rig, name=name, model_path=source), model
