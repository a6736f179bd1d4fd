"""The door case study's scene: the door cases, where the cart stands, where the knob is.

Pure geometry of the sim's world (:mod:`mrr_sim.world`, :mod:`mrr_sim.door`), shared by the
demo, the sweep and the studies that do without the graph. World frame: the door frame of
App. B's elbowink2.m: origin where the hinge axis meets the ground, z up, the closed panel in
the plane x = 0 along +y, the knob K = (0, r, H) on its +x face; the mirrored door (hinge on
the right, issue 25) lies along -y, its knob at (0, -r, H), and every placement is the thesis
door's reflected in y = 0 (cart at -y, waist start reversed). The arm's base frame
``mrr_base`` sits on the waist axis at ground level, placed by the cart pose (x, y, yaw).

What a run's perception would give the supervisor (the knob pose in ``mrr_base``) is computed
here from the sim's own door parameters: the supervisor never sees the door. No rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mrr_description
import numpy as np

#: Design Theta1_0 of the cart placement (App. B's elbowink2.m: 63 deg with Theta2_0 = -45
#: deg), deg. It leaves the wrist pitch at 6.6 deg, where the DAUJ's J2 J1 has condition number
#: 8 (it is singular at the straight wrist, pitch 0). 52 deg (pitch 15 deg, condition 3.3) was
#: tried: the force run's internal knob force did not improve (p95 32 N against 22-52 N).
PLACEMENT_THETA1_DEG = 63.0
#: Default initial placement (thesis 5.4.2 Phi_0), deg: the best of the placement study
#: (the graph sweep's ``--only placement``). The gripper faces the door, so the
#: wrist yaw starts at minus the waist angle, here +25 deg, and turns toward 0 as the door opens:
#: the DAUJ stays clear of its straight-wrist singularity (its J2 J1 is singular at pitch 0),
#: where its Jacobian (condition number up to 9) magnifies the motors' residual friction and
#: inertia into the wrist torques. From 0 deg the pull crosses it and the internal knob force
#: is 30-55 % of the pull; at -30 deg (the thesis's) the wrist would start on its +30 deg limit
#: (6.2).
WAIST_START_DEG = -25.0


@dataclass(frozen=True)
class DoorCase:
    """The world of one run (parameters of the sim only).

    Attributes:
        knob_radius: r, hinge to knob, m.
        friction_moment: M_f, pivot friction moment, N·m.
        waist_start_deg: thesis 5.4.2 initial placement: the cart stands so that the arm meets
            the handle point with this waist angle (elbowink3.m: Phi_0), deg. Default
            :data:`WAIST_START_DEG`.
        knob_height: H, m; None: the sim's (its parameters decide, 1.01 m by default).
        viscous: the hinge's viscous damping, N·m·s/rad; None: the sim's.
        closer_stiffness: the door closer's spring, N·m/rad; None: the sim's (no closer).
        closer_preload: its moment at the closed position, N·m; None: the sim's.
        hinge_side: "left" (the thesis's door) or "right" (mirrored), seen from the arm.
    """

    knob_radius: float = 0.8
    friction_moment: float = 18.0
    waist_start_deg: float = WAIST_START_DEG
    knob_height: float | None = None
    viscous: float | None = None
    closer_stiffness: float | None = None
    closer_preload: float | None = None
    hinge_side: str = "left"

    @property
    def side(self) -> int:
        """+1 for the thesis's door (knob at +y from the hinge), -1 for the mirrored one."""
        return 1 if self.hinge_side == "left" else -1

    @property
    def waist_start(self) -> float:
        """The sim's ``arm.waist_start``, rad: ``waist_start_deg``, reversed when mirrored."""
        return self.side * math.radians(self.waist_start_deg)

    def sim_parameters(self) -> dict[str, float | str]:
        """The sim's ``door.*`` parameters this case sets (the None ones are left to the sim)."""
        out: dict[str, float | str] = {
            "door.knob_radius": float(self.knob_radius),
            "door.friction_moment": float(self.friction_moment),
            "door.hinge_side": self.hinge_side,
        }
        for name in ("knob_height", "viscous", "closer_stiffness", "closer_preload"):
            value = getattr(self, name)
            if value is not None:
                out[f"door.{name}"] = float(value)
        return out


def cart_placement(door: DoorCase, assembly: str = "thesis_arm") -> tuple[float, float, float]:
    """Cart pose (x, y, yaw) in the sim's world for ``door`` (thesis App. B, elbowink3.m).

    The App. B placement puts the waist axis at H_0 + LL (cos Phi_0, sin Phi_0) with the handle
    point H_0 = (c, a) in front of the knob; Phi_0 = ``waist_start_deg``. The cart's heading
    is the App. B one for every Phi_0 (the thesis turns the arm's waist, not the cart). For
    the mirrored door the placement is reflected in y = 0.
    """
    from mrr_sim.door import DoorParams
    from mrr_sim.world import app_b_placement_near

    params = DoorParams(
        knob_radius=door.knob_radius,
        friction_moment=door.friction_moment,
        knob_height=door.knob_height if door.knob_height is not None else DoorParams.knob_height,
        hinge_side=door.hinge_side,
    )
    arm = mrr_description.get_assembly(assembly)
    # the design Theta1_0, or the nearest that keeps every joint in its limits (a knob far
    # from the thesis's 1.01 m); the sim's own start pose uses the same rule
    placement = app_b_placement_near(arm, params, math.radians(PLACEMENT_THETA1_DEG))
    c = float(
        np.linalg.norm(
            np.array(arm.frame_positions["tool"]) - np.array(arm.frame_positions["wrist_center"])
        )
    )
    reach = placement.cart.x - c  # LL
    phi0 = math.radians(door.waist_start_deg)
    return (
        c + reach * math.cos(phi0),
        door.side * (door.knob_radius + reach * math.sin(phi0)),
        placement.cart.yaw,
    )


def knob_pose_in_base(
    cart: tuple[float, float, float], knob_radius: float, knob_height: float, side: int = 1
) -> np.ndarray:
    """Grasp pose of ``tool`` at the closed door's knob, in ``mrr_base`` (4x4).

    The sim's door (mrr_sim.door): hinge at the world origin, closed panel in the plane x = 0
    along +y (``side`` +1) or -y (-1, mirrored), knob K = (0, side r, H) on its +x face. The
    grasp frame has +y into the door (world -x) and z up, so x = y cross z = world +y, for
    either door.
    """
    x, y, yaw = cart
    c, s = math.cos(yaw), math.sin(yaw)
    R_world_base = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    R_world_tool = np.column_stack([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    g = np.eye(4)
    g[:3, :3] = R_world_base.T @ R_world_tool
    knob = np.array([0.0, side * knob_radius, knob_height])
    g[:3, 3] = R_world_base.T @ (knob - np.array([x, y, 0]))
    return g


def rotation_about_hinge(angle: float) -> np.ndarray:
    """4x4 rotation by ``angle`` about the door's hinge axis (the world z axis), rad."""
    c, s = math.cos(angle), math.sin(angle)
    g = np.eye(4)
    g[:2, :2] = [[c, -s], [s, c]]
    return g


def base_in_world(cart: tuple[float, float, float]) -> np.ndarray:
    """4x4 pose of ``mrr_base`` in the world for the cart pose (x m, y m, yaw rad)."""
    x, y, yaw = cart
    g = rotation_about_hinge(yaw)
    g[:2, 3] = [x, y]
    return g


def knob_pose_on_arc(
    cart: tuple[float, float, float],
    knob_radius: float,
    knob_height: float,
    door_angle: float,
    side: int = 1,
) -> np.ndarray:
    """Grasp pose of ``tool`` at the knob of the door opened by ``door_angle`` rad, in ``mrr_base``.

    The knob turns with the door about the hinge; the door opens towards +x, a negative turn
    about +z (positive for the mirrored door, ``side`` -1). At ``door_angle`` 0 this is
    :func:`knob_pose_in_base`.
    """
    base = base_in_world(cart)
    grasp_world = base @ knob_pose_in_base(cart, knob_radius, knob_height, side)
    return np.linalg.inv(base) @ rotation_about_hinge(-side * door_angle) @ grasp_world


def start_posture(door: DoorCase, assembly: str = "thesis_arm") -> dict[str, float]:
    """The sim's start posture of the arm at the cart placement of ``door``, rad per joint.

    The App. B posture with the waist at ``waist_start_deg`` and the wrist yaw at minus it (the
    gripper faces the door); both reversed for the mirrored door.
    """
    from mrr_sim.door import DoorParams
    from mrr_sim.world import app_b_placement

    arm = mrr_description.get_assembly(assembly)
    start = dict(app_b_placement(arm, DoorParams(knob_radius=door.knob_radius)).joints)
    start["waist"] = door.waist_start
    start["wrist_yaw"] = -door.waist_start
    return start
