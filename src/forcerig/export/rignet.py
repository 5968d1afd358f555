"""RigNet rig text (Xu et al., SIGGRAPH 2020): the format RigNet's data set and tools read.

One record per line, fields separated by spaces::

    joints NAME X Y Z                 one line per joint, in skeleton order
    root NAME                         the root joint
    skin VERTEX NAME W NAME W ...     one line per mesh vertex (0-based, the mesh's order)
    hier PARENT CHILD                 one line per bone

Coordinates are in the mesh's own frame and units. Names may not contain white space. Numbers
are written in Python's shortest round-trip form, so reading gives back the same float64 values.
"""

from __future__ import annotations

import os

import numpy as np

from ..core.errors import InputError, OptionError
from ..core.tree import parents_first
from ..io.atomic import atomic_write_text


def rignet_text(skeleton, binding) -> str:
    """The RigNet text of a skeleton ``(j joints)`` and a binding ``(n, S)``."""
    names = [str(n) for n in skeleton.names]
    for name in names:
        if not name or any(c.isspace() for c in name):
            raise OptionError(f"joint name {name!r} cannot be written to RigNet text (white space)")
    positions = np.asarray(skeleton.positions, dtype=np.float64)
    parents = np.asarray(skeleton.parents)
    joints = np.asarray(binding.joints, dtype=np.int64)
    weights = np.asarray(binding.weights, dtype=np.float64)
    if joints.size and (joints.min() < 0 or joints.max() >= len(names)):
        raise OptionError(f"binding refers to joint {int(joints.max())} of {len(names)}")
    lines = [f"joints {name} {_num(x)} {_num(y)} {_num(z)}" for name, (x, y, z) in zip(names, positions)]
    roots = np.flatnonzero(parents < 0)
    lines += [f"root {names[int(r)]}" for r in roots]
    for vertex in range(len(joints)):
        pairs = [
            f"{names[int(j)]} {_num(w)}"
            for j, w in zip(joints[vertex], weights[vertex])
            if w > 0
        ]
        lines.append(f"skin {vertex} " + " ".join(pairs))
    lines += [f"hier {names[int(p)]} {names[c]}" for c, p in enumerate(parents) if p >= 0]
    return "\n".join(lines) + "\n"


def _num(value) -> str:
    return repr(float(value))


def write_rignet(rig, path) -> None:
    """Write a rig's skeleton and skin weights as RigNet rig text, atomically.

    Parameters
    ----------
    rig : Rig
        ``skeleton`` (j joints) and ``binding`` (``(n, S)``, n the input vertices).
    path : str or os.PathLike
        Destination ``.txt``; an error midway leaves no file.

    Raises
    ------
    OptionError
        A joint name holds white space.
    """
    atomic_write_text(path, rignet_text(rig.skeleton, rig.binding))


def read_rignet(path):
    """Read RigNet rig text.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    skeleton : Skeleton
        Joints ordered parents first, keeping the file's order where it already is (files we
        write come back in the same order). Surface distances and forces are NaN (the format
        has none); edges are the bones.
    binding : Binding
        ``(n, S)`` with S the most joints on one ``skin`` line, rows renormalised to sum to 1,
        unused slots joint 0 weight 0; ``method`` is ``"rignet"``.

    Raises
    ------
    InputError
        Missing file, unknown record, bad numbers, unknown joint names, several roots, a joint
        without a parent, a cycle, vertices without ``skin`` lines. The message names the file
        and the line.
    """
    from ..core.results import Binding, Skeleton

    source = os.fspath(path)
    if not os.path.exists(source):
        raise InputError("no such file", source)
    try:
        with open(source, encoding="utf-8") as handle:
            lines = handle.read().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read RigNet text ({type(exc).__name__}: {exc})", source) from None

    names: list[str] = []
    index: dict[str, int] = {}
    positions: list[tuple[float, float, float]] = []
    roots: list[tuple[str, int]] = []
    hier: list[tuple[str, str, int]] = []
    skins: dict[int, list[tuple[str, float]]] = {}

    def fail(number, message):
        raise InputError(f"line {number}: {message}", source)

    for number, line in enumerate(lines, start=1):
        words = line.split()
        if not words:
            continue
        kind = words[0]
        if kind == "joints":
            if len(words) != 5:
                fail(number, "expected 'joints NAME X Y Z'")
            name = words[1]
            if name in index:
                fail(number, f"joint {name!r} defined twice")
            index[name] = len(names)
            names.append(name)
            positions.append(tuple(_float(w, number, fail) for w in words[2:]))
        elif kind == "root":
            if len(words) != 2:
                fail(number, "expected 'root NAME'")
            roots.append((words[1], number))
        elif kind == "hier":
            if len(words) != 3:
                fail(number, "expected 'hier PARENT CHILD'")
            hier.append((words[1], words[2], number))
        elif kind == "skin":
            if len(words) < 4 or len(words) % 2:
                fail(number, "expected 'skin VERTEX NAME WEIGHT [NAME WEIGHT ...]'")
            try:
                vertex = int(words[1])
            except ValueError:
                fail(number, f"vertex index {words[1]!r} is not an integer")
            if vertex < 0:
                fail(number, f"vertex index {vertex} is negative")
            if vertex in skins:
                fail(number, f"vertex {vertex} has a second 'skin' line")
            skins[vertex] = [
                (words[k], _float(words[k + 1], number, fail)) for k in range(2, len(words), 2)
            ]
        else:
            fail(number, f"unknown record {kind!r} (expected joints, root, skin or hier)")

    if not names:
        raise InputError("no 'joints' lines: not a RigNet rig file", source)
    n = len(names)
    if len(roots) != 1:
        raise InputError(f"expected one 'root' line, found {len(roots)}", source)
    root_name, root_line = roots[0]
    if root_name not in index:
        fail(root_line, f"root {root_name!r} is not a joint")
    file_parents = np.full(n, -1, dtype=np.int64)
    for parent, child, number in hier:
        for name in (parent, child):
            if name not in index:
                fail(number, f"unknown joint {name!r}")
        if file_parents[index[child]] >= 0:
            fail(number, f"joint {child!r} has a second parent")
        if child == root_name:
            fail(number, f"the root {child!r} cannot have a parent")
        file_parents[index[child]] = index[parent]
    orphans = [names[k] for k in range(n) if file_parents[k] < 0 and names[k] != root_name]
    if orphans:
        raise InputError(f"joint {orphans[0]!r} has no parent and is not the root", source)

    order, parents = parents_first(file_parents)
    if len(order) != n:
        raise InputError("the 'hier' lines form a cycle", source)
    new_index = np.empty(n, dtype=np.int64)
    new_index[order] = np.arange(n)

    n_vertices = max(skins) + 1 if skins else 0
    missing = sorted(set(range(n_vertices)) - set(skins))
    if missing:
        raise InputError(f"vertex {missing[0]} has no 'skin' line", source)
    width = max((len(v) for v in skins.values()), default=1)
    joints = np.zeros((n_vertices, width), dtype=np.int64)
    weights = np.zeros((n_vertices, width), dtype=np.float64)
    for vertex, pairs in skins.items():
        for slot, (name, weight) in enumerate(pairs):
            if name not in index:
                raise InputError(f"skin of vertex {vertex} names unknown joint {name!r}", source)
            if weight < 0:
                raise InputError(f"skin of vertex {vertex} has negative weight {weight}", source)
            joints[vertex, slot] = new_index[index[name]]
            weights[vertex, slot] = weight
    total = weights.sum(axis=1)
    if (total <= 0).any():
        raise InputError(f"vertex {int(np.flatnonzero(total <= 0)[0])} has zero total weight", source)
    weights /= total[:, None]
    joints[weights == 0] = 0

    bones = np.stack([parents[1:], np.arange(1, n)], axis=1).astype(np.int64)
    skeleton = Skeleton(
        positions=np.array(positions, dtype=np.float64)[order],
        parents=parents.astype(np.int64),
        names=tuple(names[k] for k in order),
        surface_distance=np.full(n, np.nan),
        force=np.full(n, np.nan),
        edges=np.sort(bones, axis=1).reshape(-1, 2),
    )
    return skeleton, Binding(joints=joints, weights=weights, method="rignet")


def _float(text, number, fail):
    try:
        value = float(text)
    except ValueError:
        fail(number, f"{text!r} is not a number")
    if not np.isfinite(value):
        fail(number, f"{text!r} is not a finite number")
    return value
