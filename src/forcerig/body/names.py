"""Bone names read into roles, in any of the common conventions.

:func:`role_of` reads one name; :func:`roles_of` reads a whole skeleton and uses its hierarchy
and positions where names alone do not say enough. Roles are those of
:mod:`forcerig.body.roles`; sides are the character's own (``.L`` is its left).

How a name is read
------------------
A name is cut into a side and words. Namespaces (``mixamorig:``, ``Armature|``) and the
prefixes ``DEF-``, ``ORG-``, ``b_`` (with its trailing ``_NNN`` index), ``J_Bip_``, ``CC_Base_``
and ``Bip01``/``Bip001`` go first. The side is read from ``Left``/``Right`` (``LeftArm``,
``leftUpperArm``, ``HandLeft``), from a separated letter (``.L``, ``_l``, ``-l``, ``L.``,
``l-``, ``Bip01 L Forearm``, ``arm_joint_L_1``) or, in short names, from a leading ``l``/``r``
before a known word (``lelbo``, ``rknee``, ``lShldr``, ``LHipJoint``). The words left say what
the joint is:

============  ==========================================================================
kind          words (compared without case; ``+`` joins words of one name)
============  ==========================================================================
hips          hips, hip (central), pelvis, Bip01 Pelvis, DEF-spine (Rigify's hips)
spine         spine, abdomen, torso, chest, upper chest, thorax, waist, lower back, back,
              shoulders (a quadruped's withers), body, center
neck, head    neck, head, skull (face: the head of a fish only)
jaw, ear      jaw, lower jaw, chin, lower/bottom mouth, mouth base; ear
girdle        shoulder, clavicle, collar (front); pelvis-side bones (``LHipJoint``)
upper limb    upper arm, arm, humerus, shldr, sholda; thigh, up leg, upper leg, femur,
              hip (sided)
lower limb    forearm, lower arm, elbow, elbo; shin, calf, leg, lower leg, low leg, down
              leg, knee
end of limb   hand, wrist, palm; foot, feet, ankle, foot IK (a deforming foot)
toe           toe, toes, toe base, ball
fingers       thumb, index, middle, ring, pinky/little, by number, by
              proximal/intermediate/distal, or metacarpal/phalanx names (WebXR)
chains        tail, wing, fin/flipper, numbered legs of many-legged bodies
              (top/mid/bottom, front/middle/back)
============  ==========================================================================

``front``/``fore`` and ``back``/``hind``/``rear`` on a leg say which pair it is. Words of helper
bones (IK, pole targets, controls, slots, ``root``, ``master``, ``weapon``) and of ends (``end``,
``tip``, ``top``, ``leaf``, ``nub``) give no role. Names made only of ``Bone``, ``Joint``,
``node`` and numbers give no role: such rigs (Quaternius's wolf, cat and birds) are not read.

Readings that need the skeleton (:func:`roles_of`)
--------------------------------------------------
* Chains are numbered from the root outward: spine, neck and tail joints (``Tail_Base``,
  ``Tail_Mid``, ``Tail_Mid.001`` ... ``tail1``, ``tail2`` ...), the spine of a humanoid as
  ``spine``, ``chest``, ``upper_chest`` (two joints: ``spine``, ``chest``; more than three: the
  middle ones get none), ears (the first joint is ``ear``).
* Limbs are read as chains per side and pair. Where every joint's name gives a segment (girdle,
  upper, lower, end, toe) and no joint repeats its ancestor's, the names decide, so a missing
  joint stays missing (a fruit character's ``LeftArm`` > ``LeftHand``). Otherwise the joints are
  ordered along the limb (pieces hanging from another root, like Quaternius's IK feet, after
  the piece above them, by height along ``up``) and walked from the body: a joint keeps its
  name's segment when that comes after the previous joint's, else it takes the next segment; a
  first joint the name does not place is the girdle when the next is named the upper joint,
  else the upper joint. So a quadruped's hind leg of hip, stifle, hock, fetlock reads
  ``back_upper_leg`` (hip), ``back_lower_leg`` (stifle), ``back_foot`` (hock, the anatomical
  ankle), ``back_toe``, as the glTF fox (``LeftLeg01``, ``LeftLeg02``, ``LeftFoot01``,
  ``LeftFoot02``) and Mesh2Motion (``Back_Leg_Upper``, ``_Lower``, ``Back_Foot``) name them,
  and Quaternius's 2021 ``BackLeg``, ``BackUpperLeg``, ``BackLowerLeg`` (hip, stifle, hock)
  read the same way; Blender duplicates (``L.UpperLeg.001``) are limbs of their own.
* CMU motion capture: a ``LeftShoulder`` below a ``LeftCollar`` is the upper arm (the collar is
  the girdle, ``LeftElbow`` the forearm); in Mixamo, ``LeftShoulder`` is the girdle. This falls
  out of the walk.
* Finger chains of four deforming joints (Quaternius 2022: ``Index1..4``) start at the
  metacarpal, which gets no role; three joints are proximal, intermediate and distal.
* The same role twice (KayKit's ``wrist.l`` and ``hand.l``, Rigify's twist bones
  ``DEF-forearm.L.001``) stays with the joint nearest the root.
* ``hips``, where no joint is named so, is the central joint the hind legs hang from
  (Quaternius's animals: ``Back``; the dwarf: ``middle``).
* The plan, when not given: wings make ``winged``; three leg pairs or more ``multilegged``;
  front and back legs ``quadruped``, unless the front limbs end far above the ground (kaiju,
  T-rex: then their front limbs are arms and the plan ``humanoid``); arms and legs ``humanoid``;
  a body chain, fins or a tail without limbs ``limbless``; nothing read: ``generic``, whose
  joints get no role.

Plan-dependent readings
-----------------------
The limbs read the same in every plan and are then given the plan's roles: the front limbs are
a humanoid's arms (``shoulder``, ``upper_arm``, ``forearm``, ``hand``), a quadruped's front
legs (``shoulder``, ``front_upper_leg`` ... ``front_toe``), a winged body's wings (``wing1`` at
the shoulder joint ... ``wing4``) and a many-legged body's first leg pair; the hind limbs are
legs (``thigh`` ... ``toe``) or back legs. Unseparated numbers on ``Spine``/``Neck`` are
Mixamo's for a humanoid (``Spine`` = ``spine``, ``Spine1`` = ``chest``, ``Spine2`` =
``upper_chest``; a second neck joint ``Neck1`` gets none); numbers after ``_`` or ``.``
(``spine_01``, ``DEF-spine.001``) count from 1; in other plans all numbers count from 1.
``leftThumbProximal`` (VRM 1.0, lower-case ``left``) is the thumb's second joint,
``LeftThumbProximal`` (Unity) its first.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .roles import FINGERS, PLANS

__all__ = ["role_of", "roles_of", "read_plan"]

# Limb segments: 0 girdle (clavicle / pelvis side), 1 upper, 2 lower, 3 end (hand, foot), 4 toe.
GIRDLE, UPPER, LOWER, END, TOE = 0, 1, 2, 3, 4

_HELPER_WORDS = {"ik", "pole", "poletarget", "target", "pt", "control", "ctrl", "slot",
                 "handslot", "mch", "master", "orient", "tracker", "headtracker", "root", "all",
                 "weapon", "prop", "helper", "nub", "end", "tip", "leaf", "site",
                 "legcontrol", "armcontrol", "legorient", "armorient", "attach", "socket",
                 "twist", "roll", "pad", "vent", "backpack", "eyes", "eye", "nose", "tongue",
                 "stomach", "mouth", "topmouth"}
_END_WORDS = {"end", "tip", "leaf", "top", "nub", "site"}
_GENERIC_WORDS = {"bone", "joint", "node", "jnt", "bn", "b", "j"}

_FINGER_WORDS = {"thumb": "thumb", "index": "index", "middle": "middle", "mid": "middle",
                 "ring": "ring", "pinky": "little", "little": "little", "pinkie": "little"}

# Words of one limb part (compact: the words joined without case or separators).
_ARM_UPPER = {"upperarm", "arm", "uparm", "humerus", "shldr", "sholda", "shoulderjoint",
              "bicep", "uprarm"}
_ARM_LOWER = {"forearm", "lowerarm", "elbow", "elbo", "loarm", "radius", "lowarm", "forarm"}
_ARM_END = {"hand", "wrist", "palm", "fist"}
_GIRDLE_FRONT = {"shoulder", "clavicle", "collar", "collarbone", "scapula"}
_LEG_UPPER = {"thigh", "upleg", "upperleg", "uprleg", "femur", "upperlegs"}
_LEG_LOWER = {"shin", "calf", "lowerleg", "lowleg", "downleg", "knee", "tibia", "loleg",
              "crus"}
_LEG_END = {"foot", "feet", "ankle", "footik", "paw", "hoof"}
_LEG_TOE = {"toe", "toes", "toebase", "ball", "toe0"}
_LEG_AMBIGUOUS = {"leg"}                   # Mixamo's LeftLeg is the shin; Quaternius's BackLeg not
_GIRDLE_HIND = {"hipjoint", "pelvis", "hipbone", "shoulder"}   # a sided pelvis bone

_CENTRAL = {
    "hips": "hips", "hip": "hips", "pelvis": "hips",
    "spine": "spine", "abdomen": "spine", "torso": "spine", "chest": "spine",
    "upperchest": "spine", "thorax": "spine", "waist": "spine", "lowerback": "spine",
    "back": "spine", "shoulders": "spine", "body": "spine", "center": "spine",
    "spineupper": "spine", "spinelower": "spine", "belly": "spine",
    "neck": "neck", "head": "head", "skull": "head",
    "jaw": "jaw", "lowerjaw": "jaw", "chin": "jaw", "lowermouth": "jaw", "bottommouth": "jaw",
    "mouthbase": "jaw",
}
_PAIR_WORDS = {"front": "front", "fore": "front", "top": "front", "first": "front",
               "mid": "mid", "middle": "mid", "center": "mid",
               "back": "back", "hind": "back", "rear": "back", "bottom": "back"}

_SIDE_WORD = {"l": "L", "r": "R", "left": "L", "right": "R"}

_PREFIXES = re.compile(r"^(?:DEF|ORG|J_Bip_[LRC]|J_Bip|CC_Base|Bip0*1)(?=[-_ .]|$)[-_ .]*",
                       re.IGNORECASE)


@dataclass(frozen=True)
class _Parsed:
    """One name, read: its side (``L``, ``R`` or None), words (lower case, in order) and the
    numbers in it, with whether the first number was written after a separator."""

    side: str | None
    words: tuple
    numbers: tuple
    separated: bool
    rigify: bool
    vrm: bool


@dataclass(frozen=True)
class _Reading:
    """What a name says, before the plan: ``kind`` is ``central`` (``part`` hips, spine, neck,
    head, jaw), ``limb`` (``front``: front limb / arm, ``seg`` 0-4 or None when ambiguous,
    ``pair`` for a numbered leg pair), ``finger`` (``part`` the finger, ``seg`` 1-3, or 0 for a
    metacarpal), ``tail``, ``ear``, ``wing``, ``fin`` (``part`` the fin group); ``index`` is the
    number in the name (None when there is none)."""

    kind: str
    part: str = ""
    side: str | None = None
    front: bool | None = None
    seg: int | None = None
    pair: str | None = None
    index: int | None = None
    explicit: bool = True


def _split_words(text: str) -> list[str]:
    """Words of ``text``: split at separators, lower-to-upper case changes and letter/digit
    boundaries, lower-cased."""
    text = re.sub(r"([a-z])([A-Z])", r"\1 \2", text)
    text = re.sub(r"([A-Z]+)([A-Z][a-z])", r"\1 \2", text)
    text = re.sub(r"([A-Za-z])(\d)", r"\1 \2", text)
    text = re.sub(r"(\d)([A-Za-z])", r"\1 \2", text)
    return [w.lower() for w in re.split(r"[^A-Za-z0-9]+", text) if w]


_KNOWN_FOR_SHORT = (_ARM_UPPER | _ARM_LOWER | _ARM_END | _GIRDLE_FRONT | _LEG_UPPER | _LEG_LOWER
                    | _LEG_END | _LEG_TOE | set(_FINGER_WORDS) | {"hip", "hipjoint", "eye",
                                                                  "ear", "shoulder"})


def _parse(name: str) -> _Parsed:
    raw = str(name).strip()
    raw = re.split(r"[:|]", raw)[-1]
    rigify = bool(re.match(r"^DEF[-_.]", raw))
    fox = re.match(r"^b_(.+?)(?:_\d+)?$", raw)
    if fox:
        raw = fox.group(1)
    raw = _PREFIXES.sub("", raw)
    side = None
    vrm = bool(re.match(r"^(left|right)[A-Z]", raw))
    # Left/Right as a word anywhere (LeftArm, leftUpperArm, HandLeft, Left_Arm).
    m = re.search(r"(?:^|(?<=[a-z0-9_. \-])|(?<=^))(Left|Right|left|right|LEFT|RIGHT)"
                  r"(?=[A-Z0-9_. \-]|$)", raw)
    if m:
        side = "L" if m.group(1).lower() == "left" else "R"
        raw = (raw[:m.start()] + " " + raw[m.end():]).strip()
    if side is None:
        # A separated single letter: .L  _l  -r  L.  l-  " L "  _L_
        m = re.search(r"(?:^|[-_. ])([LRlr])(?=[-_. ]|$)", raw)
        if m and not re.fullmatch(r"[LRlr]", raw):
            side = m.group(1).upper()
            raw = (raw[:m.start()] + " " + raw[m.end():]).strip()
    if side is None:
        # A letter stuck to a known word: lelbo, rknee, lShldr, LHipJoint, handL
        m = re.match(r"^([lrLR])([A-Za-z].*)$", raw)
        if m:
            rest = "".join(w for w in _split_words(m.group(2)) if not w.isdigit())
            whole = "".join(w for w in _split_words(raw) if not w.isdigit())
            if (rest in _KNOWN_FOR_SHORT or rest.rstrip("s") in _KNOWN_FOR_SHORT) \
                    and whole not in _KNOWN_FOR_SHORT and whole not in _CENTRAL:
                side = m.group(1).upper()
                raw = m.group(2)
    words = _split_words(raw)
    numbers = tuple(int(w) for w in words if w.isdigit())
    separated = bool(re.search(r"[-_. ]0*\d", raw)) or bool(re.search(r"\d{2,}", raw))
    return _Parsed(side, tuple(w for w in words if not w.isdigit()), numbers, separated,
                   rigify, vrm)


def _padded(name: str) -> bool:
    """True when the name's first number is written with a leading zero (``001``, ``_01``)."""
    m = re.search(r"\d+", name)
    return bool(m and len(m.group(0)) > 1 and m.group(0)[0] == "0")


def _finger_reading(p: _Parsed, words: list[str]) -> _Reading | None:
    """Fingers: Mixamo ``HandIndex1``, Unity ``IndexProximal``, Rigify ``f_index.01``, UE
    ``index_01``, WebXR ``index-finger-phalanx-proximal``, Biped ``Finger12``."""
    finger = next((_FINGER_WORDS[w] for w in words if w in _FINGER_WORDS), None)
    if finger is None and "finger" in words and p.numbers:
        # 3ds Max Biped: Finger0 thumb .. Finger4 little, a second digit for the segment.
        digits = str(p.numbers[0])
        finger = FINGERS[int(digits[0])] if int(digits[0]) < 5 else None
        seg = 1 + (int(digits[1:]) if len(digits) > 1 else 0)
        return _Reading("finger", finger, p.side, seg=seg) if finger and seg <= 3 else None
    if finger is None:
        return None
    if finger == "middle" and ("leg" in words or "hand" not in words and "finger" not in words
                               and not p.numbers and not {"proximal", "intermediate", "distal",
                                                          "phalanx", "metacarpal"} & set(words)):
        return None
    if any(w in _END_WORDS for w in words):
        return _Reading("end")
    if "metacarpal" in words:
        return _Reading("finger", finger, p.side, seg=1 if finger == "thumb" else 0)
    thumb_shift = 1 if finger == "thumb" else 0
    if "proximal" in words:
        # Unity's thumb proximal is the thumb's first joint; VRM 1.0's its second.
        seg = 2 if (finger == "thumb" and p.vrm) else 1
        return _Reading("finger", finger, p.side, seg=seg)
    if "intermediate" in words:
        return _Reading("finger", finger, p.side, seg=2)
    if "distal" in words:
        return _Reading("finger", finger, p.side, seg=3 if not (finger == "thumb" and "phalanx"
                                                                in words) else 3)
    if "phalanx" in words:
        return _Reading("finger", finger, p.side, seg=1 + thumb_shift)
    seg = p.numbers[0] if p.numbers else 1
    if seg == 0:
        seg = 1
    return _Reading("finger", finger, p.side, seg=seg, index=seg)


def _read(name: str) -> _Reading | None:
    """The plan-free reading of one name, or None."""
    p = _parse(name)
    words = list(p.words)
    if not words:
        return None
    compact = "".join(words)
    if p.rigify and compact == "spine" and not p.numbers:
        return _Reading("central", "hips")
    if words[-1] in _END_WORDS and len(words) > 1 or compact.startswith("headtop"):
        return None                                    # HeadTop_End, Tail_Tip, index_04_leaf
    if compact == "root" and p.side is None:
        return _Reading("root")
    if compact != "footik" and any(w in _HELPER_WORDS for w in words):
        return None                                    # IK, poles, controls, slots, ends
    if all(w in _GENERIC_WORDS for w in words):
        return None
    if compact == "face" and p.side is None:
        return _Reading("central", "face")
    words = [w for w in words if w != "joint"] or words
    compact = "".join(words)
    # Pair words stuck to a limb word (Godot's "frontleg", "backleg").
    m = re.fullmatch(r"(front|fore|back|hind|rear|top|mid|bottom)(leg|upleg|upperleg|lowerleg|"
                     r"lowleg|foot|shoulder)", words[0]) if words else None
    if m:
        words = [m.group(1), m.group(2)] + words[1:]
        compact = "".join(words)
    index = p.numbers[0] if p.numbers else None
    # Chains.
    if words[0] == "tail" or compact in ("sting",):
        return _Reading("tail", index=index)
    if words[0] == "ear":
        return _Reading("ear", side=p.side, index=index)
    if "wing" in words:
        return _Reading("wing", side=p.side, index=index)
    if "fin" in words or "flipper" in words:
        group = "".join(w for w in words if w not in ("fin", "flipper")) or "fin"
        if index is not None and group == "fin":
            group = f"{index:03d}"
            index = None
        return _Reading("fin", group, side=p.side, index=index)
    finger = _finger_reading(p, words)
    if finger is not None:
        return finger if finger.kind == "finger" else None
    if compact in ("ff",):
        return _Reading("limb", side=p.side, front=True, seg=None, explicit=False)
    if compact in ("ffb",):
        return _Reading("limb", side=p.side, front=False, seg=None, explicit=False)
    index = p.numbers[0] if p.numbers else None
    # Pair qualifiers (front/back legs, numbered leg pairs).
    pair = None
    rest = list(words)
    if compact in _KNOWN_FOR_SHORT or compact in _CENTRAL:
        pass                                             # ForeArm, BackFoot... are not pairs
    elif rest and rest[0] in _PAIR_WORDS and len(rest) > 1:
        pair = _PAIR_WORDS[rest.pop(0)]
    elif len(rest) > 1 and rest[0] in ("leg", "legs") and rest[1] in _PAIR_WORDS:
        pair = _PAIR_WORDS[rest.pop(1)]
    if rest and rest[0] == "leg" and len(rest) > 1 and pair is None and p.side is None:
        pass
    body = "".join(w for w in rest if w not in ("leg", "legs", "joint")) if pair else ""
    if pair is not None:
        # FrontUpLeg, Front_Leg_Upper, BackLowerLeg, BackShoulder, Back_Leg_Pelvis, TopLeg2
        key = "".join(rest)
        keyset = {key, body}
        if keyset & (_GIRDLE_FRONT | {"pelvis", "legpelvis", "legshoulder"}):
            seg = GIRDLE
        elif keyset & ({"upleg", "upperleg", "legupper", "up", "upper", "thigh"} | _ARM_UPPER):
            seg = UPPER
        elif keyset & ({"lowleg", "lowerleg", "leglower", "low", "lower", "shin", "knee"}
                       | _ARM_LOWER):
            seg = LOWER
        elif keyset & ({"foot", "legfoot", "feet", "ankle", "legankle", "hand", "paw"}):
            seg = END
        elif keyset & ({"toe", "legtoe", "foottip"}):
            seg = TOE
        elif key in ("leg", "legs"):
            # TopLeg1..3 (numbered segments); Godot's frontleg001 is a Blender duplicate.
            seg = index if (index is not None and p.numbers and not _padded(name)
                            and 1 <= index <= 3) else None
        else:
            return None
        if p.side is None:
            if p.numbers and key in ("leg",):
                return None
            return None
        return _Reading("limb", side=p.side, front=pair == "front", seg=seg, pair=pair,
                        index=index, explicit=seg is not None)
    if compact in _CENTRAL and p.side is None:
        return _Reading("central", _CENTRAL[compact], index=index)
    if compact == "headtop" or compact.startswith("headtop"):
        return None
    if p.side is None:
        if compact in ("upperchest",):
            return _Reading("central", "spine", index=index)
        return None
    # Sided limb parts.
    if compact in _GIRDLE_FRONT:
        return _Reading("limb", side=p.side, front=True, seg=GIRDLE, index=index)
    if compact in _ARM_UPPER:
        return _Reading("limb", side=p.side, front=True, seg=UPPER, index=index,
                        explicit=not (compact == "arm" and index is not None))
    if compact in _ARM_LOWER:
        return _Reading("limb", side=p.side, front=True, seg=LOWER, index=index)
    if compact in _ARM_END or compact.startswith("palm"):
        return _Reading("limb", side=p.side, front=True, seg=END, index=index)
    if compact in ("hipjoint", "hipbone"):
        return _Reading("limb", side=p.side, front=False, seg=GIRDLE, index=index)
    if compact in _LEG_UPPER or compact == "hip":
        return _Reading("limb", side=p.side, front=False, seg=UPPER, index=index)
    if compact in _LEG_LOWER:
        return _Reading("limb", side=p.side, front=False, seg=LOWER, index=index)
    if compact in _LEG_END:
        return _Reading("limb", side=p.side, front=False, seg=END, index=index)
    if compact in _LEG_TOE:
        return _Reading("limb", side=p.side, front=False, seg=TOE, index=index)
    if compact in _LEG_AMBIGUOUS:
        # Mixamo/Godot "Leg" is the shin; numbered legs (leg_joint_L_1, LeftLeg01) are read
        # by order along the chain.
        if index is not None:
            return _Reading("limb", side=p.side, front=False, seg=None, index=index,
                            explicit=False)
        return _Reading("limb", side=p.side, front=False, seg=LOWER, index=index)
    if compact in ("armjoint",):
        return _Reading("limb", side=p.side, front=True, seg=None, index=index, explicit=False)
    if compact in ("legjoint",):
        return _Reading("limb", side=p.side, front=False, seg=None, index=index,
                        explicit=False)
    if compact in ("footback", "midleg"):
        return _Reading("limb", side=p.side, front=False, seg=None, index=index,
                        explicit=False)
    return None


# ---------------------------------------------------------------------------------------------
# Readings into roles


_ARM_ROLES = {GIRDLE: "shoulder", UPPER: "upper_arm", LOWER: "forearm", END: "hand"}
_LEG_ROLES = {UPPER: "thigh", LOWER: "shin", END: "foot", TOE: "toe"}
_QUAD_FRONT = {GIRDLE: "shoulder", UPPER: "front_upper_leg", LOWER: "front_lower_leg",
               END: "front_foot", TOE: "front_toe"}
_QUAD_BACK = {UPPER: "back_upper_leg", LOWER: "back_lower_leg", END: "back_foot",
              TOE: "back_toe"}
_HUMAN_SPINE = ("spine", "chest", "upper_chest")


def _limb_role(r: _Reading, plan: str, seg: int | None, pair_number: int | None = None,
               n_pairs: int = 3) -> str | None:
    if seg is None or r.side is None:
        return None
    s = r.side
    if plan == "humanoid":
        table = _ARM_ROLES if r.front else _LEG_ROLES
    elif plan == "quadruped":
        table = _QUAD_FRONT if r.front else _QUAD_BACK
    elif plan == "winged":
        if r.front:
            return f"wing{seg}.{s}" if 1 <= seg <= 4 else None
        table = _LEG_ROLES
    elif plan == "multilegged":
        if pair_number is None:
            pair_number = {"front": 1, "mid": 2, "back": n_pairs}.get(
                r.pair or ("front" if r.front else "back"), None)
            if r.pair is None and r.front is None:
                return None
        if not 1 <= seg <= 3 or pair_number is None:
            return None
        return f"leg{pair_number}_{seg}.{s}"
    else:
        return None
    role = table.get(seg)
    return f"{role}.{s}" if role else None


def _render(r: _Reading | None, plan: str, p: _Parsed | None = None) -> str | None:
    """A reading given the plan's role, from the name alone (numbers as written)."""
    if r is None or plan == "generic":
        return None
    if r.kind == "central":
        part = r.part
        if part == "spine":
            if plan == "humanoid":
                k = r.index
                if k is None:
                    return "spine"
                zero_based = p is not None and not p.separated and not p.rigify
                pos = k if zero_based else k - 1
                return _HUMAN_SPINE[pos] if 0 <= pos < 3 else None
            if plan in ("limbless", "multilegged"):
                return f"body{r.index or 1}"
            return f"spine{r.index or 1}"
        if part == "neck":
            if plan == "humanoid":
                zero_based = p is not None and not p.separated
                return "neck" if r.index is None or (r.index == 1 and not zero_based) else None
            if plan in ("limbless", "multilegged"):
                return None
            return f"neck{r.index or 1}"
        if part == "hips":
            return "body1" if plan in ("limbless", "multilegged") else "hips"
        if part == "jaw":
            return "jaw" if plan in ("humanoid", "quadruped") else None
        if part == "face":
            return "head" if plan == "limbless" else None
        return part                                   # head
    if r.kind == "limb":
        if plan == "limbless":
            return None
        return _limb_role(r, plan, r.seg, pair_number=r.index if plan == "multilegged"
                          and r.pair is None and False else None)
    if r.kind == "finger":
        if plan != "humanoid" or r.seg is None or not 1 <= r.seg <= 3 or r.side is None:
            return None
        return f"{r.part}{r.seg}.{r.side}"
    if r.kind == "tail":
        return f"tail{r.index or 1}" if plan != "limbless" else None
    if r.kind == "ear":
        return f"ear.{r.side}" if r.side and plan == "quadruped" else None
    if r.kind == "wing":
        if r.side is None:
            return None
        if plan == "winged":
            return f"wing{r.index or 1}.{r.side}"
        return None
    if r.kind == "fin":
        if plan != "limbless" or r.side is None:
            return None
        try:
            k = int(r.part)
        except ValueError:
            k = 1
        return f"fin{k}.{r.side}"
    return None


def _plan_of_name(r: _Reading | None) -> str | None:
    """The plan a single name implies, if any."""
    if r is None:
        return None
    if r.kind == "limb" and r.pair is not None:
        return "multilegged" if r.pair == "mid" else "quadruped"
    if r.kind == "wing":
        return "winged"
    if r.kind == "fin":
        return "limbless"
    return "humanoid"


def role_of(name: str, plan: str | None = None) -> str | None:
    """The role a bone name gives, read from the name alone.

    Parameters
    ----------
    name : str
        A bone name in any of the conventions this module reads (module docstring).
    plan : str or None
        The body plan (:data:`forcerig.body.roles.PLANS`); None reads the plan the name itself
        implies (``FrontUpLeg.L`` a quadruped's, ``Wing2.L`` a winged body's, ``LeftForeArm``
        a humanoid's).

    Returns
    -------
    str or None
        The role, or None when the name says none (helpers, ends, ``Bone.012``) or the plan has
        no such role. Numbered chains keep the name's number; :func:`roles_of` renumbers them
        along the skeleton.
    """
    if plan is not None and plan not in PLANS:
        raise ValueError(f"unknown body plan {plan!r}; expected one of {', '.join(PLANS)}")
    reading = _read(name)
    if plan is None:
        plan = _plan_of_name(reading) or "humanoid"
    if reading is not None and reading.kind == "limb" and reading.seg is None:
        # Ambiguous without the chain: numbered legs read in order from 1.
        if reading.index is not None and 1 <= reading.index <= 4:
            reading = _with(reading, seg=reading.index)
        elif plan == "multilegged" and reading.index is not None:
            reading = _with(reading, seg=reading.index)
    if plan == "multilegged" and reading is not None and reading.kind == "limb":
        return _multileg_name_role(name, reading)
    return _render(reading, plan, _parse(name))


def _multileg_name_role(name: str, r: _Reading) -> str | None:
    """``Leg3_02.L`` (this package's scheme: pair 3, segment 2), ``TopLeg1.L`` (front pair)."""
    m = re.match(r"^\s*leg[_ ]?(\d+)[_ .]0*(\d+)", re.split(r"[:|]", name)[-1], re.IGNORECASE)
    if m and r.side:
        pair, seg = int(m.group(1)), int(m.group(2))
        return f"leg{pair}_{seg}.{r.side}" if 1 <= seg <= 3 and pair >= 1 else None
    pair_number = {"front": 1, "mid": 2}.get(r.pair)
    if pair_number is None or r.seg is None or r.side is None or not 1 <= r.seg <= 3:
        return None
    return f"leg{pair_number}_{r.seg}.{r.side}"


def _with(r: _Reading, **changes) -> _Reading:
    values = {f: getattr(r, f) for f in r.__dataclass_fields__}
    values.update(changes)
    return _Reading(**values)


# ---------------------------------------------------------------------------------------------
# Whole skeletons


def read_plan(names, parents=None, positions=None, *, up=None) -> str:
    """The body plan a skeleton's names imply (see the module docstring), ``generic`` when
    none is read."""
    readings = [_read(n) for n in names]
    return _infer_plan(readings, _depths(parents, len(readings)) if parents is not None
                       else None, parents, positions, up)


def _depths(parents, n):
    parents = np.asarray(parents, dtype=np.int64).reshape(-1)
    depth = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        chain = []
        j = i
        while j >= 0 and depth[j] < 0 and len(chain) <= n:
            chain.append(j)
            j = int(parents[j])
        base = -1 if j < 0 else int(depth[j])
        for k in reversed(chain):
            base += 1
            depth[k] = base
    return depth


def _infer_plan(readings, depth, parents, positions, up) -> str:
    sided = [r for r in readings if r is not None and r.side is not None]
    pairs = {r.pair for r in sided if r.kind == "limb" and r.pair is not None}
    if len(pairs) >= 3:
        return "multilegged"
    if any(r.kind == "wing" for r in sided):
        return "winged"
    front = [i for i, r in enumerate(readings) if r is not None and r.kind == "limb"
             and r.side is not None and r.front]
    hind = [i for i, r in enumerate(readings) if r is not None and r.kind == "limb"
            and r.side is not None and r.front is False]
    if front and hind and positions is not None:
        # Front limbs that end near the ground are front legs (the glTF fox's UpperArm,
        # ForeArm, Hand), far above it arms (a kaiju's Front_Leg_*).
        return "humanoid" if _front_limbs_are_arms(front, hind, positions, up) else "quadruped"
    if pairs >= {"front", "back"} or (front and hind and pairs):
        return "quadruped"
    if front or hind or any(r is not None and r.kind == "finger" for r in readings):
        return "humanoid"
    if any(r is not None and r.kind in ("fin",) for r in readings):
        return "limbless"
    central = [r for r in readings if r is not None and r.kind in ("central", "tail")]
    if central:
        return "limbless"
    return "generic"


def _up_vector(up):
    if up is None:
        return np.array([0.0, 1.0, 0.0])
    up = np.asarray(up, dtype=np.float64).reshape(3)
    return up / np.linalg.norm(up)


def _front_limbs_are_arms(front, hind, positions, up) -> bool:
    """True when the front limbs end far above the ground the hind limbs stand on (a biped's
    arms), measured along ``up``: their lowest joint is above the hind limbs' lowest by more
    than a third of the hind limbs' height span."""
    positions = np.asarray(positions, dtype=np.float64)
    height = positions @ _up_vector(up)
    hind_h = height[hind]
    span = hind_h.max() - hind_h.min()
    if span <= 0:
        return False
    return bool(height[front].min() - hind_h.min() > span / 3)


def roles_of(names, parents, positions, plan: str | None = None, *, up=None,
             deforming=None) -> tuple:
    """One role per joint of a skeleton, read from its names, hierarchy and positions.

    Parameters
    ----------
    names : sequence of str, (j,)
        Bone names.
    parents : (j,) int
        Parent index per joint, -1 for a root (several roots allowed, in any order).
    positions : (j, 3) float
        Joint positions (any frame; only heights along ``up`` are used).
    plan : str or None
        The body plan; None reads it from the names (:func:`read_plan`).
    up : (3,) float or None
        The up direction of ``positions``; None is +Y (glTF's and every shared rig's).
    deforming : (j,) bool or None
        Joints that carry weight; the others get no role (None: all may).

    Returns
    -------
    tuple of (str or None), (j,)
        A role per joint, each role at most once, sides as the names give them.
    """
    names = [str(n) for n in names]
    n = len(names)
    parents = np.asarray(parents, dtype=np.int64).reshape(-1)
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if len(parents) != n or len(positions) != n:
        raise ValueError(f"{n} names but {len(parents)} parents and {len(positions)} positions")
    if plan is not None and plan not in PLANS:
        raise ValueError(f"unknown body plan {plan!r}; expected one of {', '.join(PLANS)}")
    parsed = [_parse(name) for name in names]
    readings = [_read(name) for name in names]
    if deforming is not None:
        deforming = np.asarray(deforming, dtype=bool).reshape(-1)
        readings = [r if deforming[i] else None for i, r in enumerate(readings)]
    depth = _depths(parents, n)
    if plan is None:
        plan = _infer_plan(readings, depth, parents, positions, up)
    roles: list[str | None] = [None] * n
    if plan == "generic":
        return tuple(roles)
    height = positions @ _up_vector(up)
    root_of = _roots(parents)
    sizes = np.bincount(root_of, minlength=n)
    main = int(np.argmax(sizes))

    def order(indices):
        return sorted(indices, key=lambda i: (root_of[i] != main, depth[i], -height[i], i))

    # Limbs, per side and pair.
    groups: dict = {}
    for i, r in enumerate(readings):
        if r is not None and r.kind == "limb" and r.side is not None:
            # Blender's duplicate suffix (L.UpperLeg.001) makes a limb of its own.
            dup = re.search(r"\.\d{3}$", names[i]) is not None
            key = (r.side, r.front, r.pair if plan == "multilegged" else None, dup)
            groups.setdefault(key, []).append(i)
    pair_names = sorted({k[2] for k in groups if k[2] is not None},
                        key=lambda p: ("front", "mid", "back").index(p))
    for key, members in groups.items():
        members, segs = _limb_segments(members, readings, parents, height, depth)
        pair_number = (pair_names.index(key[2]) + 1) if key[2] is not None else None
        for i, seg in zip(members, segs):
            roles[i] = _limb_role(readings[i], plan, seg, pair_number=pair_number,
                                  n_pairs=len(pair_names))
    # Fingers: four-joint chains start at the metacarpal.
    fingers: dict = {}
    for i, r in enumerate(readings):
        if r is not None and r.kind == "finger" and r.side is not None:
            fingers.setdefault((r.side, r.part), []).append(i)
    for (side, finger), members in fingers.items():
        members = order(members)
        explicit = [readings[i].seg for i in members]
        if plan != "humanoid":
            continue
        if len(members) == 4 and all(readings[i].index is not None for i in members):
            explicit = [None, 1, 2, 3]
        for i, seg in zip(members, explicit):
            roles[i] = f"{finger}{seg}.{side}" if seg is not None and 1 <= seg <= 3 else None
    # Central chains.
    central = {part: order([i for i, r in enumerate(readings)
                            if r is not None and r.kind == "central" and r.part == part])
               for part in ("hips", "spine", "neck", "head", "jaw", "face")}
    hips = central["hips"][:1]
    if not hips:
        hips = _hips_from_legs(readings, parents, plan)
    if plan in ("limbless", "multilegged"):
        _body_chain(roles, readings, central, hips, order, plan, parents)
    else:
        for i in hips:
            roles[i] = "hips"
        spine = [i for i in central["spine"] if i not in hips]
        if hips:
            # Spine joints above the hips (a root "Body") have no role.
            spine = [i for i in spine if not _has_ancestor(hips[0], {i}, parents)]
        if plan == "humanoid":
            names3 = _spread(len(spine), _HUMAN_SPINE)
            for i, role in zip(spine, names3):
                roles[i] = role
            if central["neck"]:
                roles[central["neck"][0]] = "neck"
        else:
            for k, i in enumerate(spine, 1):
                roles[i] = f"spine{k}"
            for k, i in enumerate(central["neck"], 1):
                roles[i] = f"neck{k}"
        if central["head"]:
            roles[central["head"][0]] = "head"
        elif central["face"] and plan != "humanoid":
            roles[central["face"][0]] = "head"
        if central["jaw"] and plan in ("humanoid", "quadruped"):
            roles[central["jaw"][0]] = "jaw"
        tail = order([i for i, r in enumerate(readings) if r is not None and r.kind == "tail"])
        for k, i in enumerate(tail, 1):
            roles[i] = f"tail{k}"
        if plan == "quadruped":
            for side in ("L", "R"):
                ear = order([i for i, r in enumerate(readings) if r is not None
                             and r.kind == "ear" and r.side == side])
                if ear:
                    roles[ear[0]] = f"ear.{side}"
        if plan == "winged":
            for side in ("L", "R"):
                wing = order([i for i, r in enumerate(readings) if r is not None
                              and r.kind == "wing" and r.side == side])
                for k, i in enumerate(wing, 1):
                    roles[i] = f"wing{k}.{side}" if k <= 4 else None
    # Each role once: the joint nearest the root keeps it, a Blender duplicate (``.001``) last.
    seen = set()
    dups = [re.search(r"\.\d{3}$", name) is not None for name in names]
    for i in sorted(order(range(n)), key=lambda i: dups[i]):
        if roles[i] is not None:
            if roles[i] in seen:
                roles[i] = None
            else:
                seen.add(roles[i])
    return tuple(roles)


def _spread(count: int, labels):
    """``labels`` over ``count`` chain joints: the first ones, and the last label on the last
    joint when there are more joints than labels (the middle ones get None)."""
    if count <= len(labels):
        return list(labels[:count])
    return list(labels[:-1]) + [None] * (count - len(labels)) + [labels[-1]]


def _roots(parents):
    n = len(parents)
    root = np.arange(n)
    for i in range(n):
        j, steps = i, 0
        while parents[j] >= 0 and steps <= n:
            j = int(parents[j])
            steps += 1
        root[i] = j
    return root


def _ancestors(i, parents):
    """The ancestors of joint ``i``, nearest first."""
    out, j = [], int(parents[i])
    while j >= 0 and len(out) <= len(parents):
        out.append(j)
        j = int(parents[j])
    return out


def _has_ancestor(i, ancestors, parents):
    j = int(parents[i])
    steps = 0
    while j >= 0 and steps <= len(parents):
        if j in ancestors:
            return True
        j = int(parents[j])
        steps += 1
    return False


def _hips_from_legs(readings, parents, plan):
    """The central joint the hind legs hang from, when no joint is named hips."""
    if plan not in ("humanoid", "quadruped", "winged"):
        return []
    tops = []
    for i, r in enumerate(readings):
        if r is not None and r.kind == "limb" and r.front is False and r.side is not None:
            j = int(parents[i])
            if j >= 0 and (readings[j] is None or readings[j].kind == "central"):
                tops.append(j)
    if not tops:
        return []
    values, counts = np.unique(tops, return_counts=True)
    best = int(values[np.argmax(counts)])
    if readings[best] is not None and readings[best].kind == "central" \
            and readings[best].part in ("neck", "head", "jaw"):
        return []
    return [best]


def _body_chain(roles, readings, central, hips, order, plan, parents):
    """Limbless and many-legged bodies: ``body1`` at the root end of the body chain, then
    toward the tail; the head as named (a fish's ``Face`` when no head is named)."""
    n = len(readings)
    chain = list(hips) + [i for i in central["spine"] if i not in hips]
    tail = [i for i, r in enumerate(readings) if r is not None and r.kind == "tail"]
    if plan == "limbless":
        # A fish's "Root" that carries weight is the first body joint.
        tail += [i for i in range(n) if readings[i] is not None and readings[i].kind == "root"]
    chain = order(set(chain) | set(tail))
    for k, i in enumerate(chain, 1):
        roles[i] = f"body{k}"
    if central["head"]:
        roles[central["head"][0]] = "head"
    elif central["face"]:
        roles[central["face"][0]] = "head"
    if plan == "limbless":
        groups = {}
        for i, r in enumerate(readings):
            if r is not None and r.kind == "fin" and r.side is not None:
                groups.setdefault(r.part, {}).setdefault(r.side, []).append(i)
        keys = sorted(groups, key=_fin_group_key)
        for k, key in enumerate(keys, 1):
            for side, members in groups[key].items():
                roles[order(members)[0]] = f"fin{k}.{side}"


def _fin_group_key(group: str):
    rank = {"top": 0, "front": 0, "mid": 1, "middle": 1, "bottom": 2, "back": 2}
    for word, value in rank.items():
        if group.startswith(word):
            return (value, group)
    return (1, group)


def _limb_segments(members, readings, parents, height, depth):
    """One limb's joints ordered from the body, and their segments (0 girdle .. 4 toe, None).

    Where every joint's name gives a segment and no two are equal, the names decide (sorted by
    segment). Otherwise the joints are ordered along the limb: pieces hanging from different
    tops (an IK foot under the root) by the height of their top joint, highest first, each
    piece from its top down; the segments then follow the order (module docstring).
    """
    explicit = {i: readings[i].seg if readings[i].explicit else None for i in members}
    member_set = set(members)
    if all(s is not None for s in explicit.values()) and not any(
            explicit[j] == explicit[i] for i in members for j in _ancestors(i, parents)
            if j in member_set):
        # Names decide; siblings of one segment (Quaternius's palms) are left to the caller.
        ordered = sorted(members, key=lambda i: (explicit[i], depth[i], i))
        return ordered, [explicit[i] for i in ordered]

    def top(i):
        best, j, steps = i, int(parents[i]), 0
        while j >= 0 and steps <= len(parents):
            if j in member_set:
                best = j
            j = int(parents[j])
            steps += 1
        return best

    tops = {i: top(i) for i in members}
    members = sorted(members, key=lambda i: (-height[tops[i]], tops[i], depth[i], i))
    explicit = [readings[i].seg if readings[i].explicit else None for i in members]
    segs: list = []
    previous = -1
    for k, seg in enumerate(explicit):
        if seg is not None and seg > previous:
            current = seg
        elif seg is None and k == 0:
            # A first joint the name does not place: the girdle when the next one is named
            # the upper joint (Quaternius's BackLeg > BackUpLeg), else the upper joint itself.
            following = explicit[1] if len(explicit) > 1 else None
            current = GIRDLE if following == UPPER else UPPER
        else:
            current = previous + 1
        previous = current
        segs.append(current if current <= TOE else None)
    return members, segs
