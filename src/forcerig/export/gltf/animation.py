"""Animations in a glTF document: the rig's joints as a retargeting target, and retargeted
motions written as named glTF animations onto the file's own joint nodes.

Works on the parsed document (:func:`.glb.parse_glb`) so that any skinned file, ours or an
artist's, keeps everything it holds; the joint nodes' rest transforms are read from the file
(no identity rest rotation is assumed) and each frame's local transform is
``inverse(parent world) @ joint world``, where a joint's world matrix is its bind matrix turned
by the motion's rotation and moved to the motion's position.
"""

from __future__ import annotations

import copy

import numpy as np
from scipy.spatial.transform import Rotation

from ...body.names import roles_of
from ...core.errors import InputError
from ...io.glb import node_matrix, read_accessor
from ...motion.retarget import Target, plan_of_roles, retarget

__all__ = ["target_from_document", "motion_channels", "add_animations", "animate_document"]

FLOAT = 5126
#: A joint's translation is keyed when it moves more than this fraction of the rig's height.
TRANSLATION_TOLERANCE = 1e-6


def _skin_of(document, source):
    nodes = document.get("nodes") or []
    skinned = [n for n in nodes if n.get("mesh") is not None and n.get("skin") is not None]
    skins = document.get("skins") or []
    if not skins:
        raise InputError("has no skin: forcerig animates skinned rigs", source)
    return int(skinned[0]["skin"]) if skinned else 0


def target_from_document(document: dict, blob: bytes, source: str, roles=None, plan=None,
                         up=None, front=None):
    """The rig of a glTF document as a retargeting :class:`~forcerig.motion.retarget.Target`.

    Parameters
    ----------
    document, blob
        The parsed file.
    source : str
        Its name, for messages.
    roles : sequence or dict, optional
        One role per skin joint, or ``{joint name: role}``; default the roles kept in the
        skin's ``extras.forcerig.roles``, else read from the joint names
        (:func:`forcerig.body.names.roles_of`).
    plan : str, optional
        The rig's body plan (default: the skin's ``extras.forcerig.body.plan``, else read
        from the roles).
    up, front : (3,) float, optional
        The rig's orientation (default: ``extras.forcerig.body``, else found from the roles).

    Returns
    -------
    target : Target
    joint_nodes : list of int
        The node of each target joint.
    """
    skin = document["skins"][_skin_of(document, source)]
    joint_nodes = [int(k) for k in skin.get("joints") or []]
    if not joint_nodes:
        raise InputError("its skin has no joints", source)
    nodes = document["nodes"]
    parent_of = {}
    for k, node in enumerate(nodes):
        for child in node.get("children") or []:
            parent_of[child] = k
    slot = {k: i for i, k in enumerate(joint_nodes)}
    parents = np.full(len(joint_nodes), -1, dtype=np.int64)
    for i, k in enumerate(joint_nodes):
        p = parent_of.get(k)
        while p is not None and p not in slot:
            p = parent_of.get(p)
        parents[i] = slot[p] if p is not None else -1
    if skin.get("inverseBindMatrices") is not None:
        ibm = read_accessor(document, blob, skin["inverseBindMatrices"]).reshape(-1, 4, 4)
        bind = np.linalg.inv(ibm.transpose(0, 2, 1))
    else:
        bind = np.repeat(np.eye(4)[None], len(joint_nodes), axis=0)
    names = tuple(nodes[k].get("name") or f"joint_{i}" for i, k in enumerate(joint_nodes))
    extras = skin.get("extras") if isinstance(skin.get("extras"), dict) else {}
    ours = extras.get("forcerig") if isinstance(extras.get("forcerig"), dict) else {}
    body = ours.get("body") if isinstance(ours.get("body"), dict) else {}
    if up is None and front is None and body.get("up") is not None and body.get("front") is not None:
        up, front = np.asarray(body["up"], float), np.asarray(body["front"], float)
    plan = plan or body.get("plan")
    if isinstance(roles, dict):
        roles = tuple(roles.get(n) for n in names)
    elif roles is None:
        kept = ours.get("roles")
        if isinstance(kept, list) and len(kept) == len(names):
            roles = tuple(r if isinstance(r, str) else None for r in kept)
        else:
            roles = names_to_roles(names, parents, bind[:, :3, 3], plan)
    if plan is None:
        plan = plan_of_roles(roles)
    return Target(names=names, parents=parents, roles=tuple(roles), bind=bind, plan=plan,
                  up=up, front=front, source=source), joint_nodes


def names_to_roles(names, parents, positions, plan=None):
    """Roles read from bone names (:func:`forcerig.body.names.roles_of`)."""
    plan = plan if plan not in (None, "generic") else None
    return tuple(roles_of(list(names), np.asarray(parents), np.asarray(positions), plan))


def _static_world(document):
    nodes = document["nodes"]
    parent_of = {}
    for k, node in enumerate(nodes):
        for child in node.get("children") or []:
            parent_of[child] = k
    local = [node_matrix(n) for n in nodes]
    world = [None] * len(nodes)

    def get(k):
        if world[k] is None:
            p = parent_of.get(k)
            world[k] = local[k] if p is None else get(p) @ local[k]
        return world[k]

    for k in range(len(nodes)):
        get(k)
    return parent_of, local, world


def motion_channels(document: dict, joint_nodes, target, motion):
    """The glTF channels of one motion: ``[(node, path, values (f, 3|4) float32)]``.

    Every joint gets a rotation channel; joints whose local translation moves (the root, and
    joints moved apart from their parent) get a translation channel too.
    """
    parent_of, local_rest, world_rest = _static_world(document)
    nodes = document["nodes"]
    n_f = motion.n_frames
    joint_of = {k: i for i, k in enumerate(joint_nodes)}
    bind_lin = target.bind[:, :3, :3]
    rot = Rotation.from_quat(motion.rotations.reshape(-1, 4)).as_matrix().reshape(
        n_f, len(joint_nodes), 3, 3)
    world = {}

    def get(k):
        if k in world:
            return world[k]
        if k in joint_of:
            i = joint_of[k]
            m = np.zeros((n_f, 4, 4))
            m[:, :3, :3] = rot[:, i] @ bind_lin[i]
            m[:, :3, 3] = motion.positions[:, i]
            m[:, 3, 3] = 1.0
        else:
            p = parent_of.get(k)
            m = (np.broadcast_to(world_rest[k], (n_f, 4, 4)) if p is None
                 else get(p) @ local_rest[k])
        world[k] = m
        return m

    height = float(np.ptp(target.positions, axis=0).max()) or 1.0
    out = []
    for i, k in enumerate(joint_nodes):
        p = parent_of.get(k)
        parent_world = get(p) if p is not None else np.broadcast_to(np.eye(4), (n_f, 4, 4))
        local = np.linalg.solve(parent_world, get(k))
        linear = local[:, :3, :3]
        linear = linear / np.linalg.norm(linear, axis=1, keepdims=True)
        quat = Rotation.from_matrix(linear).as_quat()
        # one hemisphere from frame to frame, so LINEAR interpolation takes the short way
        if n_f > 1:
            flips = np.einsum("fa,fa->f", quat[1:], quat[:-1]) < 0
            sign = np.r_[1.0, np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)]
            quat *= sign[:, None]
        out.append((k, "rotation", quat.astype(np.float32)))
        translation = local[:, :3, 3]
        rest_t = np.asarray(nodes[k].get("translation", (0.0, 0.0, 0.0)), dtype=np.float64)
        if "matrix" in nodes[k]:
            rest_t = node_matrix(nodes[k])[:3, 3]
        if p is None or target.parents[i] < 0 or np.abs(translation - rest_t).max() > TRANSLATION_TOLERANCE * height:
            out.append((k, "translation", translation.astype(np.float32)))
    return out


def add_animations(document: dict, blob: bytes, animations) -> tuple[dict, bytes]:
    """A copy of the document with ``animations`` appended, and the grown binary chunk.

    Parameters
    ----------
    animations : list of (name, times (f,) float, channels)
        ``channels`` as :func:`motion_channels` gives them.
    """
    document = copy.deepcopy(document)
    data = bytearray(blob)
    document.setdefault("accessors", [])
    document.setdefault("bufferViews", [])
    document.setdefault("animations", [])
    if not document.get("buffers"):
        document["buffers"] = [{"byteLength": 0}]

    def accessor(array, kind, minmax=False):
        array = np.ascontiguousarray(array, dtype="<f4")
        data.extend(b"\0" * (-len(data) % 4))
        document["bufferViews"].append({"buffer": 0, "byteOffset": len(data),
                                        "byteLength": array.nbytes})
        data.extend(array.tobytes())
        entry = {"bufferView": len(document["bufferViews"]) - 1, "componentType": FLOAT,
                 "count": int(len(array)), "type": kind}
        if minmax:
            flat = array.reshape(len(array), -1)
            entry["min"] = [float(v) for v in flat.min(axis=0)]
            entry["max"] = [float(v) for v in flat.max(axis=0)]
        document["accessors"].append(entry)
        return len(document["accessors"]) - 1

    taken = {a.get("name") for a in document["animations"]}
    for name, times, channels in animations:
        base, k = name, 1
        while name in taken:
            name = f"{base}.{k}"
            k += 1
        taken.add(name)
        time_accessor = accessor(np.asarray(times, np.float32), "SCALAR", minmax=True)
        samplers, targets = [], []
        for node, path, values in channels:
            samplers.append({"input": time_accessor,
                             "output": accessor(values, "VEC4" if path == "rotation" else "VEC3"),
                             "interpolation": "LINEAR"})
            targets.append({"sampler": len(samplers) - 1, "target": {"node": int(node), "path": path}})
        document["animations"].append({"name": name, "samplers": samplers, "channels": targets})
    data.extend(b"\0" * (-len(data) % 4))
    document["buffers"][0]["byteLength"] = len(data)
    return document, bytes(data)


def animate_document(document, blob, source, clips, *, roles=None, plan=None, up=None,
                     front=None, feet=True):
    """Retarget each clip onto the document's rig and append it as a named animation.

    Parameters
    ----------
    document, blob
        The parsed rig (a skinned glTF).
    source : str
        Its name, for messages.
    clips : sequence of Clip
        With roles (:meth:`~forcerig.motion.clip.Clip.read_roles`).
    roles, plan, up, front
        See :func:`target_from_document`.
    feet : bool
        See :func:`forcerig.motion.retarget.retarget`.

    Returns
    -------
    document, blob, motions
        The new document and binary chunk (the input's are not changed), and each clip's
        :class:`~forcerig.motion.retarget.Motion`.

    Raises
    ------
    InputError
        The rig has no skin or no roles, or a clip cannot go onto it (another body plan, too
        few shared roles); nothing is returned then.
    """
    target, joint_nodes = target_from_document(document, blob, source, roles=roles, plan=plan,
                                               up=up, front=front)
    if all(r is None for r in target.roles):
        raise InputError("its joints have no roles and their names follow no convention "
                         "forcerig reads (rig it with a body plan, or name its bones)", source)
    motions, animations = [], []
    for clip in clips:
        motion = retarget(clip, target, feet=feet)
        motions.append(motion)
        times = np.arange(motion.n_frames, dtype=np.float64) / motion.fps
        animations.append((motion.name, times, motion_channels(document, joint_nodes, target,
                                                               motion)))
    document, blob = add_animations(document, blob, animations)
    return document, blob, motions
