"""The six modules of the arm: node ids, module class, limits, and the driver's nominal friction.

Module classes (thesis 2.2.2, 6.1, 5.4.1):

- ``large``: the 150 N·m base joint (Table 2-1 friction 36.3 / 36.2 N·m) for ``waist`` and
  ``shoulder``. The shoulder carries the whole arm: at full reach the equivalent loads of 5.4.1
  (elbow joint 1.5 kg at 0.38 m, two 0.5 kg links, wrist tube and wrist 2.5 kg at 0.76 m, gripper
  at 0.96 m) give about 33 N·m of gravity plus up to 30 N · 0.96 m = 29 N·m of door pull, and the
  harmonic drive's ~36 N·m friction must be overcome on top: only the large module has margin.
- ``mrr2``: the compact MRR2 joint (Table 6-1 friction 15.0 / 19.6 N·m) for ``elbow``,
  ``wrist_m1``, ``wrist_m3`` and ``gripper_roll``. The thesis gives no rating; 40 N·m is used:
  the elbow sees about 13 N·m gravity + 17 N·m pull at full reach, and the rating must exceed
  the 19.6 N·m friction with room for compensation.

Joint ranges: the defaults of a standalone driver, equal to the description's
(urdf/modules/module_types.yaml, urdf/assemblies/thesis_arm.yaml; the graph's params file is
checked against it): waist 360 deg of travel (thesis 6.2) centred on the zero pose, ±180 deg;
shoulder and elbow ±120 deg; the DAUJ wrist motors m1/m3 ±180 deg (motor zero is the straight
wrist, and the ±30 deg pitch/yaw box needs more than ±90 deg through (4-11)..(4-16)); the
gripper roll ±180 deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mrr_joint_driver.friction import DirectionalFriction, FrictionParams


@dataclass(frozen=True)
class ModuleSpec:
    """Static description of one module (SI units)."""

    name: str
    node_id: int
    module_type: str
    rated_torque: float
    position_min: float
    position_max: float


MODULE_RATING = {"large": 150.0, "mrr2": 40.0}

MODULES: dict[str, ModuleSpec] = {
    spec.name: spec
    for spec in (
        ModuleSpec("waist", 1, "large", 150.0, -math.pi, math.pi),
        ModuleSpec("shoulder", 2, "large", 150.0, -math.radians(120), math.radians(120)),
        ModuleSpec("elbow", 3, "mrr2", 40.0, -math.radians(120), math.radians(120)),
        ModuleSpec("wrist_m1", 4, "mrr2", 40.0, -math.pi, math.pi),
        ModuleSpec("wrist_m3", 5, "mrr2", 40.0, -math.pi, math.pi),
        ModuleSpec("gripper_roll", 6, "mrr2", 40.0, -math.pi, math.pi),
    )
}

#: The driver's nominal friction (its belief, never the sim's truth): the thesis's measured
#: breakaway torques as static friction, Coulomb at 92 % of it, generic Stribeck/viscous terms.
NOMINAL_FRICTION: dict[str, FrictionParams] = {
    "large": FrictionParams(
        positive=DirectionalFriction(
            coulomb=33.4, static=36.3, stribeck_velocity=0.02, viscous=5.0
        ),
        negative=DirectionalFriction(
            coulomb=33.3, static=36.2, stribeck_velocity=0.02, viscous=5.0
        ),
    ),
    "mrr2": FrictionParams(
        positive=DirectionalFriction(
            coulomb=13.8, static=15.0, stribeck_velocity=0.02, viscous=1.5
        ),
        negative=DirectionalFriction(
            coulomb=18.0, static=19.6, stribeck_velocity=0.02, viscous=1.5
        ),
    ),
}
