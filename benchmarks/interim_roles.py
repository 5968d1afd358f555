"""INTERIM (until branch ``names`` lands forcerig.body.names.roles_of): artists' bone names to
roles, for the common conventions of the shared data. Throwaway; not shipped."""

import re

PATTERNS = [  # (regex on the side-stripped lower-case name, humanoid role, quadruped role)
    (r"^(def-)?(hips|pelvis|hip)$", "hips", "hips"),
    (r"^(def-)?head$", "head", "head"),
    (r"^(def-)?(neck|neck_01|neck1)$", "neck", "neck1"),
    (r"^(spine|abdomen|spine_01|def-spine\.001)$", "spine", None),
    (r"^(spine1|torso|spine_02|def-spine\.002|chest)$", "chest", None),
    (r"^(spine2|spine_03|def-spine\.003)$", "upper_chest", None),
    (r"^(shoulder|clavicle|def-shoulder|front_leg_shoulder|frontshoulder|frontleg)$",
     "shoulder", "shoulder"),
    (r"^(arm|upperarm|upper_arm|def-upper_arm|sholda|arm|arm_joint_1|front_leg_upper|frontuparm)$",
     "upper_arm", None),
    (r"^(forearm|lowerarm|def-forearm|elbo|arm_joint_2|front_leg_lower)$", "forearm", None),
    (r"^(hand|palm|wrist|def-hand|arm_joint_3|fist)$", "hand", None),
    (r"^(upleg|upperleg|thigh|def-thigh|leg_joint_1|back_leg_upper|backupleg)$", "thigh", None),
    (r"^(leg|lowerleg|calf|def-shin|knee|leg_joint_2|back_leg_lower|backlowleg|downleg)$",
     "shin", None),
    (r"^(foot|def-foot|ankle|leg_joint_3|back_leg_ankle|backfoot|footik)$", "foot", None),
    (r"^(toebase|toes|ball|def-toe|toe|leg_joint_5)$", "toe", None),
    # quadrupeds
    (r"^(frontupleg|frontupperleg|front_leg_upper|b_upperarm|upperarm)$", None, "front_upper_leg"),
    (r"^(frontlowleg|frontlowerleg|front_leg_lower|b_forearm|forearm)$", None, "front_lower_leg"),
    (r"^(frontfoot|ff|front_ankle|b_hand|hand)$", None, "front_foot"),
    (r"^(backupleg|backupperleg|back_leg_upper|b_leg01)$", None, "back_upper_leg"),
    (r"^(backlowleg|backlowerleg|back_leg_lower|b_leg02)$", None, "back_lower_leg"),
    (r"^(backfoot|ffb|back_ankle|b_foot01)$", None, "back_foot"),
]


def _side(name):
    n = name
    for pat, side in ((r"^(b_)?left", "L"), (r"^(b_)?right", "R")):
        m = re.match(pat, n, re.I)
        if m:
            return n[m.end():], side
    m = re.search(r"[._-]([lr])$", n, re.I)
    if m:
        return n[:m.start()], m.group(1).upper()
    m = re.match(r"^([lr])[.-]", n, re.I)
    if m:
        return n[m.end():], m.group(1).upper()
    m = re.search(r"_([lr])_", n, re.I)
    if m:
        return n[:m.start()] + "_" + n[m.end():], m.group(1).upper()
    m = re.match(r"^([lr])(hip|knee|ankle|toe|sholda|elbo|wrist)$", n, re.I)
    if m:
        return m.group(2), m.group(1).upper()
    return n, None


def roles_of(names, plan):
    out = []
    seen = set()
    for name in names:
        base, side = _side(name)
        base = re.sub(r"_\d+$", "", base) if base.lower().startswith("b_") else base
        key = base.lower().replace("b_", "", 1) if base.lower().startswith("b_") else base.lower()
        key = re.sub(r"^(b_)", "", key)
        role = None
        for pat, hum, quad in PATTERNS:
            if re.match(pat, key):
                r = hum if plan == "humanoid" else quad
                if r is None:
                    continue
                role = r
                break
        if role is not None and role not in ("hips", "head", "neck", "neck1", "spine",
                                               "chest", "upper_chest"):
            if side is None:
                role = None
            else:
                role = f"{role}.{side}"
        if role in seen:
            role = None
        if role is not None:
            seen.add(role)
        out.append(role)
    return out
