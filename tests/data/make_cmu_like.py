"""Write ``cmu_like_walk.bvh``: the shipped KayKit walk (CC0) retargeted onto a skeleton laid
out and named as CMU's motion-capture conversions are, and written as they are written.

    PYTHONPATH=src python tests/data/make_cmu_like.py

The skeleton: ``Hips`` with hip offset joints at the pelvis centre (``LHipJoint``, ``RHipJoint``,
no length) before ``LeftUpLeg`` > ``LeftLeg`` > ``LeftFoot`` > ``LeftToeBase``, ``LowerBack`` >
``Spine`` > ``Spine1`` > ``Neck`` > ``Neck1`` > ``Head``, and ``LeftCollar`` > ``LeftShoulder``
(the upper arm) > ``LeftElbow`` > ``LeftWrist`` from ``Spine1``; ``End Site`` blocks at the toes,
head and wrists. The file: inches, 120 fps, ``Zrotation Xrotation Yrotation`` channels, three
on every joint but the root (six). Joint places are the KayKit knight's scaled to 1.7 m.
"""

import os

import numpy as np

from forcerig.motion.bvh import bvh_text
from forcerig.motion.read import read_clip
from forcerig.motion.retarget import Target, retarget

HERE = os.path.dirname(os.path.abspath(__file__))

#: (name, parent, role whose rest place it takes, or None: its parent's place).
JOINTS = [
    ("Hips", None, "hips"),
    ("LHipJoint", "Hips", None), ("LeftUpLeg", "LHipJoint", "thigh.L"),
    ("LeftLeg", "LeftUpLeg", "shin.L"), ("LeftFoot", "LeftLeg", "foot.L"),
    ("LeftToeBase", "LeftFoot", "toe.L"), ("LeftToeBase_tip", "LeftToeBase", "toe_tip.L"),
    ("RHipJoint", "Hips", None), ("RightUpLeg", "RHipJoint", "thigh.R"),
    ("RightLeg", "RightUpLeg", "shin.R"), ("RightFoot", "RightLeg", "foot.R"),
    ("RightToeBase", "RightFoot", "toe.R"), ("RightToeBase_tip", "RightToeBase", "toe_tip.R"),
    ("LowerBack", "Hips", None), ("Spine", "LowerBack", "spine"), ("Spine1", "Spine", "chest"),
    ("Neck", "Spine1", "neck"), ("Neck1", "Neck", "neck"), ("Head", "Neck1", "head"),
    ("Head_tip", "Head", "head_tip"),
    ("LeftCollar", "Spine1", None), ("LeftShoulder", "LeftCollar", "upper_arm.L"),
    ("LeftElbow", "LeftShoulder", "forearm.L"), ("LeftWrist", "LeftElbow", "hand.L"),
    ("LeftWrist_tip", "LeftWrist", "hand_tip.L"),
    ("RightCollar", "Spine1", None), ("RightShoulder", "RightCollar", "upper_arm.R"),
    ("RightElbow", "RightShoulder", "forearm.R"), ("RightWrist", "RightElbow", "hand.R"),
    ("RightWrist_tip", "RightWrist", "hand_tip.R"),
]


def cmu_target(clip):
    """The CMU-laid-out skeleton at the clip's rest places, as a retargeting target."""
    _, rest = clip.rest_world()
    at = {r: rest[k] for k, r in enumerate(clip.roles) if r}
    at["neck"] = at["chest"] + 0.5 * (at["head"] - at["chest"])
    for side, sign in (("L", 1.0), ("R", -1.0)):
        at[f"toe_tip.{side}"] = at[f"toe.{side}"] + np.array([0.0, 0.0, 0.08])
        at[f"hand_tip.{side}"] = at[f"hand.{side}"] + np.array([sign * 0.08, 0.0, 0.0])
    at["head_tip"] = at["head"] + np.array([0.0, 0.2, 0.0])
    names = [n for n, _, _ in JOINTS]
    parents = np.array([names.index(p) if p else -1 for _, p, _ in JOINTS])
    positions = np.zeros((len(names), 3))
    for k, (name, parent, role) in enumerate(JOINTS):
        positions[k] = at[role] if role else positions[parents[k]]
    # the collar sits between the chest and the shoulder, the neck's second joint above the first
    for side in ("Left", "Right"):
        collar, shoulder = names.index(f"{side}Collar"), names.index(f"{side}Shoulder")
        positions[collar] = 0.6 * positions[names.index("Spine1")] + 0.4 * positions[shoulder]
    neck1 = names.index("Neck1")
    positions[neck1] = 0.5 * (positions[names.index("Neck")] + positions[names.index("Head")])
    roles = {"Hips": "hips", "LeftUpLeg": "thigh.L", "LeftLeg": "shin.L", "LeftFoot": "foot.L",
             "LeftToeBase": "toe.L", "RightUpLeg": "thigh.R", "RightLeg": "shin.R",
             "RightFoot": "foot.R", "RightToeBase": "toe.R", "Spine": "spine", "Spine1": "chest",
             "Neck": "neck", "Head": "head", "LeftCollar": "shoulder.L",
             "LeftShoulder": "upper_arm.L", "LeftElbow": "forearm.L", "LeftWrist": "hand.L",
             "RightCollar": "shoulder.R", "RightShoulder": "upper_arm.R",
             "RightElbow": "forearm.R", "RightWrist": "hand.R"}
    height = float(np.ptp(positions[:, 1]))
    bind = np.repeat(np.eye(4)[None], len(names), axis=0)
    bind[:, :3, 3] = positions * (1.7 / height)
    return Target(names=tuple(names), parents=parents, roles=tuple(roles.get(n) for n in names),
                  bind=bind, plan="humanoid", source="cmu-like")


def main():
    clip = read_clip("walk").resampled(120.0)
    target = cmu_target(clip)
    motion = retarget(clip, target, feet=False)
    text = bvh_text(motion.as_clip(target), order="ZXY", scale=1.0 / 0.0254, end_sites=True)
    with open(os.path.join(HERE, "cmu_like_walk.bvh"), "w", encoding="ascii", newline="\n") as f:
        f.write(text.replace("\n", "\r\n"))  # CMU's conversions have DOS line ends


if __name__ == "__main__":
    main()
