"""Package data: the small, permissively licensed models bundled for the demo and the examples
(see LICENSES.md), and the shipped joint-placement model."""

from __future__ import annotations

import os

HERE = os.path.dirname(os.path.abspath(__file__))

#: Quaternius "Wolf" (CC0 1.0), bind-pose mesh.
WOLF = os.path.join(HERE, "wolf.obj")
#: Quaternius "Male_Casual" (CC0 1.0), bind-pose mesh, T-pose.
MALE_CASUAL = os.path.join(HERE, "male_casual.obj")

#: The model ``forcerig demo`` rigs.
DEMO_MODEL = WOLF

#: The learned joint placement shipped with forcerig (:mod:`forcerig.skeleton.placement`).
PLACEMENT = os.path.join(HERE, "placement.json")
