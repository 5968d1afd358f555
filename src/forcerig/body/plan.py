"""Body plan: what a model is (issue "Know the body", item 2), from its curve skeleton and
shape in the frame :mod:`forcerig.body.orient` found, and :func:`find_body`, the body stage
of :func:`forcerig.rig`.

The skeleton's limbs (:func:`forcerig.body.orient.limb_chains`) are read in the model's frame
(:func:`limb_census`): *legs* stand on the floor (:func:`forcerig.body.orient.leg_ends`),
*long limbs* leave the mirror plane without reaching the floor (arms, wings, tentacles,
fingers), and the body's extents along up, front and across say how it lies. The plans, in
the order they are tried (:func:`classify`):

``multilegged``
    six or more legs, or fewer than four and legs and long limbs together
    :data:`PLAN_RULES` ``many`` or more (legs that do not all reach the floor: spiders,
    octopus arms);
``quadruped``
    four or five legs; or two or three legs spread far along the front (front and hind
    legs, some not seen);
``winged``
    two legs and a pair of limbs longer than ``wing`` of the model's size;
``limbless``
    at most one leg or two short ones under a low body (flippers), and a body lying along its
    length (``elongation``) or a long spine (``spine``: a coiled snake);
``humanoid``
    two or three legs otherwise;
``generic``
    anything else, and the fallback of ``auto``: today's pipeline.

The thresholds are :data:`PLAN_RULES`; ``benchmarks/body_report.py`` scores them, and any
setting of them, by leave-one-pack-out over the artists' rigs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..core.errors import OptionError
from ..core.results import Body
from .orient import (MIN_LEGS, OFF_PLANE, Orientation, _leg_ends, _strided, feet_apart,
                     find_orientation, limb_chains, model_size)
from ..core.defaults import BODY_CHOICES
from .roles import PLANS

#: What ``plan`` accepts: ``auto`` or one of the plans.
PLAN_CHOICES = BODY_CHOICES
assert PLAN_CHOICES[1:] == PLANS  # the options (in core) name the plans of the roles

#: The plan rules' thresholds (fractions of the model's size, its longest extent, unless
#: said): a limb is *long* from ``long``; legs and long limbs that make a multilegged body,
#: ``many``; wings are a pair of limbs from ``wing`` long; two legs spread along the front
#: by ``spread`` are a quadruped's; a body whose extent along up is under ``low`` of its size
#: with only two legs swims on flippers; a limbless body's length is ``elongation`` times its
#: height and width, or its skeleton's longest path ``spine`` times its size (a coiled snake).
PLAN_RULES = {"long": 0.3, "many": 7, "wing": 0.7, "spread": 0.2, "low": 0.38,
              "elongation": 2.0, "spine": 1.5}

#: How many limbs each plan needs (legs and long limbs together; a limbless body needs its
#: one chain of joints), for a plan forced on a mesh.
LIMBS_NEEDED = {"humanoid": 4, "quadruped": 4, "winged": 4, "multilegged": 6, "limbless": 0,
                "generic": 0}


@dataclass(frozen=True)
class LimbCensus:
    """The skeleton's limbs read in a model's frame.

    Attributes
    ----------
    legs : int
        Feet on the floor.
    long_limbs : int
        Limbs off the mirror plane that are not legs and reach :data:`PLAN_RULES` ``long``.
    left, right : int
        Of the long limbs, those on the model's left and right.
    wing_pairs : int
        Pairs (one each side) of limbs longer than ``wing``.
    feet_spread : float
        The feet's extent along the front, a fraction of the size.
    height, length, width : float
        The interior's extents along up, front and across, fractions of the size.
    chain_joints : int
        Joints on the longest path of the skeleton (a limbless body's spine).
    spine : float
        The length of the skeleton's longest path, a fraction of the size.
    loops : int
        Independent loops of the skeleton's own graph (``Skeleton.edges``: handles, rings).
    """

    legs: int
    long_limbs: int
    left: int
    right: int
    wing_pairs: int
    feet_spread: float
    height: float
    length: float
    width: float
    chain_joints: int
    spine: float = 0.0
    loops: int = 0

    @property
    def limbs(self) -> int:
        """Legs and long limbs together."""
        return self.legs + self.long_limbs


def limb_census(points, interior, joints, parents, orientation: Orientation,
                rules: dict | None = None, *, edges=None) -> LimbCensus:
    """Count a skeleton's legs and long limbs in the frame of ``orientation``.

    Parameters
    ----------
    points : (k, 3) float
        Surface points (unit cube).
    interior : (v, 3) float
        Interior voxel centres (unit cube).
    joints : (j, 3) float
        Skeleton joints (unit cube).
    parents : (j,) int
    orientation : Orientation
        Up, front and the mirror plane, in the same frame (the plane's offset in the unit
        cube).
    rules : dict, optional
        :data:`PLAN_RULES` with any of its keys replaced.
    edges : (e, 2) int, optional
        The skeleton's own graph (``Skeleton.edges``), for its loops.

    Returns
    -------
    LimbCensus
    """
    rules = {**PLAN_RULES, **(rules or {})}
    points, interior = _strided(np.asarray(points, dtype=np.float64)), _strided(
        np.asarray(interior, dtype=np.float64))
    joints = np.asarray(joints, dtype=np.float64).reshape(-1, 3)
    size = model_size(points)
    up, front, mirror = orientation.up, orientation.front, orientation.mirror
    offset = orientation.mirror_offset
    chains = limb_chains(parents)
    feet, _ = _leg_ends(joints, chains, points, up, mirror, offset, size)
    long_left, long_right, wings_left, wings_right = 0, 0, 0, 0
    for chain in chains:
        if len(chain) < 2:
            continue
        end = joints[chain[-1]]
        if len(feet) and np.min(np.linalg.norm(feet - end, axis=1)) < 1e-9:
            continue
        side = float(end @ mirror - offset)
        if abs(side) <= OFF_PLANE * size:
            continue
        length = float(np.linalg.norm(np.diff(joints[chain], axis=0), axis=1).sum()) / size
        if length < rules["long"]:
            continue
        if side > 0:
            long_left += 1
            wings_left += length >= rules["wing"]
        else:
            long_right += 1
            wings_right += length >= rules["wing"]
    extent = [float(np.ptp(interior @ a)) / size for a in (up, front, mirror)]
    spread = float(np.ptp(feet @ front)) / size if len(feet) else 0.0
    legs = len(feet)
    if legs < MIN_LEGS and feet_apart(interior, up, mirror, offset, size):
        legs = MIN_LEGS  # legs the skeleton merged: the feet stand apart on the floor
    return LimbCensus(legs=legs, long_limbs=long_left + long_right, left=long_left,
                      right=long_right, wing_pairs=min(wings_left, wings_right),
                      feet_spread=spread, height=extent[0], length=extent[1],
                      width=extent[2], chain_joints=_longest_path(parents),
                      spine=_longest_path(parents, joints) / size,
                      loops=_loops(edges, len(joints)))


def _loops(edges, n: int) -> int:
    """Independent cycles of a graph of ``n`` joints: edges - joints + components."""
    if edges is None or n == 0:
        return 0
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    root = list(range(n))

    def find(a):
        while root[a] != a:
            root[a] = root[root[a]]
            a = root[a]
        return a

    components = n
    for a, b in edges:
        ra, rb = find(int(a)), find(int(b))
        if ra != rb:
            root[ra] = rb
            components -= 1
    return int(len(edges) - n + components)


def _longest_path(parents, joints=None):
    """Joints on the longest path of a tree (two sweeps from a leaf), or with ``joints``
    (``(j, 3)`` positions) the length of the longest path."""
    parents = np.asarray(parents, dtype=np.int64).reshape(-1)
    n = len(parents)
    if n == 0:
        return 0 if joints is None else 0.0
    neighbours: list[list[int]] = [[] for _ in range(n)]
    for child, parent in enumerate(parents.tolist()):
        if parent >= 0:
            neighbours[child].append(parent)
            neighbours[parent].append(child)
    if joints is None:
        lengths = np.ones(n)
    else:
        joints = np.asarray(joints, dtype=np.float64)
        lengths = np.zeros(n)
        child = np.flatnonzero(parents >= 0)
        lengths[child] = np.linalg.norm(joints[child] - joints[parents[child]], axis=1)
    lengths = lengths.tolist()
    parents = parents.tolist()

    def step(a, b):
        # The edge between a joint and its parent, whichever of the two is the child.
        return lengths[a] if parents[a] == b else lengths[b]

    def farthest(start):
        # A tree: the first visit of a joint is along its only path.
        reach = {start: 1.0 if joints is None else 0.0}
        queue = [start]
        for node in queue:
            for k in neighbours[node]:
                if k not in reach:
                    reach[k] = reach[node] + step(node, k)
                    queue.append(k)
        far = max(reach, key=lambda k: (reach[k], -k))
        return far, reach[far]

    end, _ = farthest(0)
    total = farthest(end)[1]
    return int(round(total)) if joints is None else float(total)


def classify(census: LimbCensus, rules: dict | None = None) -> tuple[str, float]:
    """The plan a census fits (see the module docstring) and how clearly, in [0, 1].

    Parameters
    ----------
    census : LimbCensus
    rules : dict, optional
        :data:`PLAN_RULES` with any of its keys replaced.

    Returns
    -------
    plan : str
    confidence : float
        How far the deciding count or ratio is from its threshold (``tanh`` of the margin
        in units of the threshold).
    """
    rules = {**PLAN_RULES, **(rules or {})}
    c = census
    lying = c.length / max(c.height, c.width, 1e-9)
    # Four legs and more long limbs (ears, horns, a tail) stay a quadruped.
    if c.legs >= 6 or (c.legs < 4 and c.limbs >= rules["many"]):
        return "multilegged", _clear(max(c.legs / 6.0, c.limbs / rules["many"]) - 1.0 + 0.5)
    if c.legs >= 4:
        return "quadruped", _clear(0.5 + (c.legs - 4) * 0.0)
    if c.legs >= 2:
        if c.wing_pairs >= 1:
            return "winged", _clear(0.5)
        if c.feet_spread >= rules["spread"]:
            return "quadruped", _clear(c.feet_spread / rules["spread"] - 1.0)
        if c.height < rules["low"] and lying >= rules["elongation"]:
            return "limbless", _clear(1.0 - c.height / rules["low"])
        return "humanoid", _clear(min(c.height / rules["low"] - 1.0 + 0.3, 1.0))
    # A long spine: one chain with at most a pair of limbs beside it, and no loop (a ring,
    # a handle is a thing, not a body).
    coiled = c.spine >= rules["spine"] and c.long_limbs <= 2 and c.loops == 0
    if (lying >= rules["elongation"] or coiled) and c.chain_joints >= 3:
        return "limbless", _clear(max(lying / rules["elongation"], c.spine / rules["spine"])
                                  - 1.0)
    return "generic", _clear(0.5)


def _clear(margin: float) -> float:
    return float(np.clip(np.tanh(2.0 * max(margin, 0.0)), 0.05, 1.0))


def check_plan(plan: str, census: LimbCensus) -> str | None:
    """Why ``plan`` cannot be carried by a skeleton of this census (one phrase), or None.

    A plan needs its limbs (:data:`LIMBS_NEEDED`: legs and long limbs together); a limbless
    body needs a chain of at least three joints.
    """
    needed = LIMBS_NEEDED[plan]
    if plan == "limbless":
        if census.chain_joints < 3:
            return (f"the skeleton's longest chain has {census.chain_joints} joint"
                    f"{'s' if census.chain_joints != 1 else ''}, a limbless body needs 3")
        return None
    if census.limbs < needed:
        return (f"{census.limbs} limb{'s' if census.limbs != 1 else ''} found, "
                f"{_PLAN_NOUN[plan]} has {needed}")
    return None


_PLAN_NOUN = {"humanoid": "a humanoid", "quadruped": "a quadruped", "winged": "a winged body",
              "multilegged": "a multilegged body"}


def parse_plan(value) -> str:
    """``value`` checked against :data:`PLAN_CHOICES` (case and spaces ignored).

    Raises
    ------
    OptionError
        Naming the option ``body``.
    """
    if isinstance(value, str) and value.strip().lower() in PLAN_CHOICES:
        return value.strip().lower()
    problem = f"must be one of {', '.join(PLAN_CHOICES)}, got {value!r}"
    raise OptionError(f"body {problem}", option="body", problem=problem)


def _unit_orientation(found: Orientation, model) -> Orientation:
    """``found`` with its mirror plane's offset in the unit cube."""
    offset = (found.mirror_offset - float(np.asarray(model.offset) @ found.mirror)) * model.scale
    return dataclasses.replace(found, mirror_offset=offset)


def find_body(model, field, skeleton, *, plan: str = "auto", up="auto", front="auto",
              rules: dict | None = None) -> Body:
    """The body stage of :func:`forcerig.rig`: the model's orientation and body plan.

    Parameters
    ----------
    model : Model
    field : ForceField
        Its force field (the voxel grid's interior is the volume read).
    skeleton : Skeleton
        Its curve skeleton (stages 7-13).
    plan : str
        ``auto`` (recognise it; ``generic`` when no plan fits, never an error) or a plan of
        :data:`forcerig.body.roles.PLANS` to force.
    up, front : str or (3,) float
        ``auto`` or a signed axis (``+Y``, ``-Z`` ...) or a vector to override the found one.
    rules : dict, optional
        :data:`PLAN_RULES` with any of its keys replaced (for the benchmark's
        cross-validation).

    Returns
    -------
    Body
        ``plan``, ``confidence`` (1 when the plan was forced), ``up`` and ``front`` (unit
        vectors in the input's frame; the mirror plane's normal is ``cross(up, front)``, the
        model's left: :func:`forcerig.body.orient.find_orientation` gives the plane's
        offset too).

    Raises
    ------
    OptionError
        A forced plan the skeleton cannot carry (option ``body``: "3 limbs found, a humanoid
        has 4"), or a bad ``plan``, ``up`` or ``front``.
    """
    plan = parse_plan(plan)
    found = find_orientation(model, field, skeleton, up=up, front=front)
    census = limb_census(model.vertices, field.grid.centers, model.to_unit(skeleton.positions),
                         skeleton.parents, _unit_orientation(found, model), rules,
                         edges=skeleton.edges)
    if plan == "auto":
        chosen, confidence = classify(census, rules)
    else:
        why = check_plan(plan, census)
        if why is not None:
            problem = f"{plan}: {why}"
            raise OptionError(f"body {problem}", getattr(model, "source", None),
                              option="body", problem=problem)
        chosen, confidence = plan, 1.0
    return Body(plan=chosen, confidence=float(confidence), up=found.up, front=found.front)
