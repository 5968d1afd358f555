"""Body plans and joint roles: the vocabulary every body-aware stage speaks.

A *role* says what a joint is in a body (``hips``, ``forearm.L``, ``tail2``), independent of
any naming convention: conventions (Mixamo, Unity, VRM, UE, Blender) are tables from roles to
bone names, and an artist's bone names are read back into roles. Sides are the character's
own: ``.L`` is its left. Numbered roles (``spine1``, ``tail3``, ``leg2_1.L``) count from the
body outward, from 1.

Each plan has a *structure*: its roles in parent-before-child order, each with its parent role
(``None`` for the root). Structures are built by functions, since chain lengths (spine joints,
tail joints, leg pairs) vary per model.
"""

from __future__ import annotations

PLANS = ("humanoid", "quadruped", "winged", "multilegged", "limbless", "generic")
SIDES = ("L", "R")

FINGERS = ("thumb", "index", "middle", "ring", "little")

# The 14 roles that quality targets score (issue "Know the body"): for a quadruped the front
# legs stand where a humanoid's arms do and the back legs where its legs do.
CORE_ROLES = {
    "humanoid": ("hips", "head",
                 "upper_arm.L", "forearm.L", "hand.L", "thigh.L", "shin.L", "foot.L",
                 "upper_arm.R", "forearm.R", "hand.R", "thigh.R", "shin.R", "foot.R"),
    "quadruped": ("hips", "head",
                  "front_upper_leg.L", "front_lower_leg.L", "front_foot.L",
                  "back_upper_leg.L", "back_lower_leg.L", "back_foot.L",
                  "front_upper_leg.R", "front_lower_leg.R", "front_foot.R",
                  "back_upper_leg.R", "back_lower_leg.R", "back_foot.R"),
}

# Legs as (upper, lower, foot, toe) role chains per plan, for foot contact and leg IK.
LEG_CHAINS = {
    "humanoid": tuple((f"thigh.{s}", f"shin.{s}", f"foot.{s}", f"toe.{s}") for s in SIDES),
    "quadruped": tuple((f"{end}_upper_leg.{s}", f"{end}_lower_leg.{s}", f"{end}_foot.{s}",
                        f"{end}_toe.{s}") for end in ("front", "back") for s in SIDES),
    "winged": tuple((f"thigh.{s}", f"shin.{s}", f"foot.{s}", f"toe.{s}") for s in SIDES),
}


def side_of(role: str | None) -> str | None:
    """``"L"``, ``"R"`` or ``None`` (a central role, or no role)."""
    if role is None or "." not in role:
        return None
    side = role.rsplit(".", 1)[1]
    return side if side in SIDES else None


def mirror_role(role: str | None) -> str | None:
    """The role on the other side (``forearm.L`` -> ``forearm.R``); central roles are their own
    mirror."""
    side = side_of(role)
    if side is None:
        return role
    return role[:-1] + ("R" if side == "L" else "L")


def _sided(pairs, side, central):
    """Limb roles given a side; a parent among ``central`` stays unsided."""
    return [(f"{role}.{side}", parent if parent in central else f"{parent}.{side}")
            for role, parent in pairs]


def humanoid_structure(*, fingers: bool = False) -> tuple[tuple[str, str | None], ...]:
    """The humanoid's roles and their parents: hips, three spine joints (``spine``, ``chest``,
    ``upper_chest``), neck, head, and per side shoulder, upper arm, forearm, hand, thigh, shin,
    foot and toe; with ``fingers``, thumb and four fingers of three joints each per hand."""
    central = [("hips", None), ("spine", "hips"), ("chest", "spine"),
               ("upper_chest", "chest"), ("neck", "upper_chest"), ("head", "neck")]
    limbs = [("shoulder", "upper_chest"), ("upper_arm", "shoulder"), ("forearm", "upper_arm"),
             ("hand", "forearm"), ("thigh", "hips"), ("shin", "thigh"), ("foot", "shin"),
             ("toe", "foot")]
    if fingers:
        for finger in FINGERS:
            limbs += [(f"{finger}1", "hand"), (f"{finger}2", f"{finger}1"),
                      (f"{finger}3", f"{finger}2")]
    out = list(central)
    for side in SIDES:
        out += _sided(limbs, side, {role for role, _ in central})
    return tuple(out)


def _trunk(n_spine: int, n_neck: int, n_tail: int, head=()) -> tuple[list, str]:
    """The trunk of a legged plan: hips, ``spine1..n_spine`` to the chest, ``neck1..n_neck``,
    head (then ``head``'s own roles), ``tail1..n_tail`` from the hips; and the chest's role."""
    out: list[tuple[str, str | None]] = [("hips", None)]
    parent = "hips"
    for k in range(1, n_spine + 1):
        out.append((f"spine{k}", parent))
        parent = f"spine{k}"
    chest = parent
    for k in range(1, n_neck + 1):
        out.append((f"neck{k}", parent))
        parent = f"neck{k}"
    out.append(("head", parent))
    out += list(head)
    parent = "hips"
    for k in range(1, n_tail + 1):
        out.append((f"tail{k}", parent))
        parent = f"tail{k}"
    return out, chest


def quadruped_structure(*, n_spine: int = 2, n_neck: int = 1, n_tail: int = 0,
                        jaw: bool = False, ears: bool = False
                        ) -> tuple[tuple[str, str | None], ...]:
    """The quadruped's roles: hips, ``spine1..n_spine`` to the chest, ``neck1..n_neck``, head,
    optional jaw and ears, ``tail1..n_tail`` from the hips, and per side a front leg
    (``shoulder``, ``front_upper_leg``, ``front_lower_leg``, ``front_foot``, ``front_toe``) from
    the last spine joint and a back leg (``back_upper_leg`` ... ``back_toe``) from the hips."""
    head = ([("jaw", "head")] if jaw else []) + ([("ear.L", "head"), ("ear.R", "head")]
                                                 if ears else [])
    out, chest = _trunk(n_spine, n_neck, n_tail, head)
    for side in SIDES:
        out += [(f"shoulder.{side}", chest), (f"front_upper_leg.{side}", f"shoulder.{side}"),
                (f"front_lower_leg.{side}", f"front_upper_leg.{side}"),
                (f"front_foot.{side}", f"front_lower_leg.{side}"),
                (f"front_toe.{side}", f"front_foot.{side}"),
                (f"back_upper_leg.{side}", "hips"),
                (f"back_lower_leg.{side}", f"back_upper_leg.{side}"),
                (f"back_foot.{side}", f"back_lower_leg.{side}"),
                (f"back_toe.{side}", f"back_foot.{side}")]
    return tuple(out)


def winged_structure(*, n_spine: int = 2, n_neck: int = 1, n_tail: int = 0
                     ) -> tuple[tuple[str, str | None], ...]:
    """Legs and two wings (birds, bats, dragons): hips, ``spine1..``, ``neck1..``, head,
    ``tail1..``, per side thigh, shin, foot, toe from the hips, and a wing of four joints
    (``wing1`` shoulder, ``wing2`` elbow, ``wing3`` wrist, ``wing4`` tip) from the chest."""
    out, chest = _trunk(n_spine, n_neck, n_tail)
    for side in SIDES:
        out += [(f"thigh.{side}", "hips"), (f"shin.{side}", f"thigh.{side}"),
                (f"foot.{side}", f"shin.{side}"), (f"toe.{side}", f"foot.{side}"),
                (f"wing1.{side}", chest)]
        out += [(f"wing{k}.{side}", f"wing{k - 1}.{side}") for k in (2, 3, 4)]
    return tuple(out)


def multilegged_structure(*, n_pairs: int = 3, n_body: int = 2
                          ) -> tuple[tuple[str, str | None], ...]:
    """Six or more legs (insects, spiders): ``body1..n_body`` from the root, head, and per pair
    ``k`` (1 at the front) and side three segments ``leg{k}_1..leg{k}_3``."""
    out: list[tuple[str, str | None]] = [("body1", None)]
    for k in range(2, n_body + 1):
        out.append((f"body{k}", f"body{k - 1}"))
    out.append(("head", "body1"))
    for pair in range(1, n_pairs + 1):
        for side in SIDES:
            out.append((f"leg{pair}_1.{side}", "body1"))
            out += [(f"leg{pair}_{k}.{side}", f"leg{pair}_{k - 1}.{side}") for k in (2, 3)]
    return tuple(out)


def limbless_structure(*, n_body: int = 6, fins: int = 0
                       ) -> tuple[tuple[str, str | None], ...]:
    """One body chain (fish, snakes, worms): head at the root end, ``body1..n_body`` towards
    the tail, and ``fins`` pairs of one-joint fins ``fin{k}.L/.R`` on the body."""
    out: list[tuple[str, str | None]] = [("body1", None)]
    for k in range(2, n_body + 1):
        out.append((f"body{k}", f"body{k - 1}"))
    out.append(("head", "body1"))
    for k in range(1, fins + 1):
        out += [(f"fin{k}.L", "body1"), (f"fin{k}.R", "body1")]
    return tuple(out)
