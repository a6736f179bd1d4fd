"""The door of the case study (thesis 5.3.2, App. B) as a PyBullet multibody. No rclpy.

World frame (the frame of elbowink2.m): origin where the hinge axis meets the ground, z up; the
closed door lies in the plane x = 0 and extends along +y from the hinge; the knob K is on its
+x face at (0, r, H). The door opens by pulling, towards +x, so the door angle rho is a
rotation about -z: at angle rho the knob is at (r sin rho, r cos rho, H), as in elbowink2.m.

The hinge has a pivot friction moment M_f (Coulomb, with stiction: the door does not move while
the moment of the pull stays below M_f) plus a little viscous friction b, so the door obeys
eq. (5.1), J_d rho_dd = F r - M_f sign(rho_d) - b rho_d, and a slow pull needs F = M_f / r (5.2).
Coulomb friction is PyBullet's velocity motor with target 0 and a force limit of M_f (it holds
the door still up to M_f and brakes a moving door with M_f); the viscous part is the joint's
damping.

The mirrored door (issue 25, ``hinge_side`` "right"): the same door reflected in the plane
y = 0, so it extends along -y from the hinge, its knob at (0, -r, H); it opens towards +x as
well, by a rotation about +z, and at angle rho the knob is at (r sin rho, -r cos rho, H). Seen
from the arm, which faces the door (-x), the thesis's door has its hinge on the left of the
knob and the mirrored one on the right. Every angle (rho, the closer's) keeps its sense: > 0
opens.

A door closer (issue 25; not in the thesis) adds a moment that closes the door, M_c = P + k rho:
a preload P at the closed position, which holds the door against its stop, plus a spring k. It
is applied as an external torque before every physics step (:meth:`Door.before_step`), so a
slow pull needs F = (M_f + P + k rho) / r, and a released door with M_c above M_f swings shut.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from mrr_sim.sim_errors import SimConfigError

DEG = math.pi / 180.0
#: The door's hinge, as seen from the arm facing it: "left" is the thesis's door.
HINGE_SIDES = ("left", "right")


@dataclass(frozen=True)
class DoorParams:
    """Door geometry and hinge friction (defaults: thesis 5.3.2; marked ones are assumptions).

    Attributes:
        width: panel width, hinge to free edge, m (0.900).
        knob_radius: r, distance from the hinge axis to the knob, m (0.800).
        knob_height: H, knob height above the ground, m (1.010).
        friction_moment: M_f, pivot friction moment, N·m (18; the thesis gives 16-24, and
            12-18 for the mimic door of 6.4). Settable 0..30.
        viscous: b, viscous friction of the hinge, N·m·s/rad (assumption).
        height: panel height, m (assumption).
        thickness: panel thickness, m (assumption).
        mass: panel mass, kg (assumption; with the width it sets J_d of (5.1)).
        max_angle: the door's stop when fully open, rad (assumption).
        closer_stiffness: k of the door closer, N·m/rad (0: no closer; 0..25).
        closer_preload: P of the door closer, its moment at the closed position, N·m (0..10).
        hinge_side: "left" (the thesis's door: hinge at y = 0, knob at +y) or "right" (the
            mirrored door, knob at -y), as seen from the arm facing the door.
    """

    width: float = 0.900
    knob_radius: float = 0.800
    knob_height: float = 1.010
    friction_moment: float = 18.0
    viscous: float = 0.5
    height: float = 2.000
    thickness: float = 0.040
    mass: float = 15.0
    max_angle: float = 100.0 * DEG
    closer_stiffness: float = 0.0
    closer_preload: float = 0.0
    hinge_side: str = "left"

    @property
    def side(self) -> int:
        """+1 for the thesis's door (knob at +y from the hinge), -1 for the mirrored one."""
        return 1 if self.hinge_side == "left" else -1

    def validate(self) -> None:
        """Raise :class:`SimConfigError` naming the first parameter out of range."""
        checks = [
            ("width", 0.2 <= self.width <= 3.0, "0.2..3.0 m"),
            ("knob_radius", 0.05 <= self.knob_radius < self.width, "0.05 m..width"),
            ("knob_height", 0.1 <= self.knob_height < self.height, "0.1 m..door height"),
            ("friction_moment", 0.0 <= self.friction_moment <= 30.0, "0..30 N*m"),
            ("viscous", 0.0 <= self.viscous <= 50.0, "0..50 N*m*s/rad"),
            ("thickness", 0.005 <= self.thickness <= 0.2, "0.005..0.2 m"),
            ("mass", 0.5 <= self.mass <= 200.0, "0.5..200 kg"),
            ("max_angle", 5 * DEG <= self.max_angle <= 175 * DEG, "5..175 deg"),
            ("closer_stiffness", 0.0 <= self.closer_stiffness <= 25.0, "0..25 N*m/rad"),
            ("closer_preload", 0.0 <= self.closer_preload <= 10.0, "0..10 N*m"),
        ]
        checks.append(("hinge_side", self.hinge_side in HINGE_SIDES, "'left' or 'right'"))
        for name, ok, allowed in checks:
            if not ok:
                raise SimConfigError(
                    f"door {name}={getattr(self, name)!r} is out of range {allowed}"
                )

    def closer_moment(self, angle: float) -> float:
        """M_c = P + k rho, the closer's closing moment at door angle ``angle`` rad, N·m."""
        if self.closer_stiffness == 0.0 and self.closer_preload == 0.0:
            return 0.0
        return self.closer_preload + self.closer_stiffness * max(0.0, angle)

    @property
    def inertia(self) -> float:
        """J_d of (5.1): a uniform panel about its edge, m w^2 / 3 (+ thickness), kg·m^2."""
        return self.mass * (self.width**2 + self.thickness**2) / 3.0


class Door:
    """A hinged door in a PyBullet world.

    Args:
        client: PyBullet physics client id.
        params: geometry and friction.
    """

    HINGE = 0  # joint (and link) index of the panel

    def __init__(self, client: int, params: DoorParams | None = None) -> None:
        self.params = params or DoorParams()
        self.params.validate()
        self.client = client
        p = self.params
        s = p.side
        half = np.array([0.5 * p.thickness, 0.5 * p.width, 0.5 * p.height])
        # Panel link frame = hinge frame (on the hinge axis, at the ground); the box is offset.
        panel_center = [-half[0], s * half[1], half[2]]
        self._knob_local = np.array([0.0, s * p.knob_radius, p.knob_height])
        knob_center = [0.02, s * p.knob_radius, p.knob_height]
        # Shapes sit in their link's frame (the hinge frame), offset by their own frame.
        panel_col = pb.createCollisionShape(
            pb.GEOM_BOX,
            halfExtents=half,
            collisionFramePosition=panel_center,
            physicsClientId=client,
        )
        panel_vis = pb.createVisualShape(
            pb.GEOM_BOX,
            halfExtents=half,
            visualFramePosition=panel_center,
            rgbaColor=[0.70, 0.22, 0.18, 1.0],
            physicsClientId=client,
        )
        knob_vis = pb.createVisualShape(
            pb.GEOM_SPHERE,
            radius=0.025,
            visualFramePosition=knob_center,
            rgbaColor=[0.85, 0.85, 0.80, 1.0],
            physicsClientId=client,
        )
        post_vis = pb.createVisualShape(
            pb.GEOM_CYLINDER,
            radius=0.02,
            length=p.height,
            rgbaColor=[0.3, 0.3, 0.3, 1.0],
            physicsClientId=client,
        )
        # The knob is a visual on the panel link; the grasp is a constraint to the panel.
        self.body = pb.createMultiBody(
            baseMass=0.0,
            baseVisualShapeIndex=post_vis,
            basePosition=[0.0, 0.0, 0.5 * p.height],
            linkMasses=[p.mass, 0.0],
            linkCollisionShapeIndices=[panel_col, -1],
            linkVisualShapeIndices=[panel_vis, knob_vis],
            linkPositions=[[0.0, 0.0, -0.5 * p.height], [0.0, 0.0, 0.0]],
            linkOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]],
            linkInertialFramePositions=[panel_center, [0.0, 0.0, 0.0]],
            linkInertialFrameOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]],
            linkParentIndices=[0, 1],
            linkJointTypes=[pb.JOINT_REVOLUTE, pb.JOINT_FIXED],
            # the door opens about -z (about +z mirrored): rho > 0 opens either door
            linkJointAxis=[[0.0, 0.0, -float(s)], [0.0, 0.0, 0.0]],
            physicsClientId=client,
        )
        # A massless fixed child is only a visual: give it negligible inertia so it is legal.
        pb.changeDynamics(self.body, 1, mass=1e-6, physicsClientId=client)
        # The panel's inertia about its centre, so that J_d about the hinge is m (w^2 + t^2) / 3.
        t, w, h = p.thickness, p.width, p.height
        pb.changeDynamics(
            self.body,
            self.HINGE,
            localInertiaDiagonal=[
                p.mass * (w * w + h * h) / 12.0,
                p.mass * (t * t + h * h) / 12.0,
                p.mass * (t * t + w * w) / 12.0,
            ],
            physicsClientId=client,
        )
        pb.changeDynamics(
            self.body,
            self.HINGE,
            jointLowerLimit=0.0,
            jointUpperLimit=p.max_angle,
            jointDamping=p.viscous,
            linearDamping=0.0,
            angularDamping=0.0,
            physicsClientId=client,
        )
        self.set_friction_moment(p.friction_moment)

    def set_friction_moment(self, moment: float) -> None:
        """Set M_f, the Coulomb pivot friction moment, N·m (0..30)."""
        if not 0.0 <= moment <= 30.0:
            raise SimConfigError(f"door friction moment {moment!r} N*m is out of range 0..30")
        self.friction_moment = float(moment)
        pb.setJointMotorControl2(
            self.body,
            self.HINGE,
            pb.VELOCITY_CONTROL,
            targetVelocity=0.0,
            force=self.friction_moment,
            physicsClientId=self.client,
        )

    def before_step(self) -> None:
        """Apply the closer's moment for the next physics step (nothing without a closer)."""
        p = self.params
        if p.closer_stiffness == 0.0 and p.closer_preload == 0.0:
            return  # the common case: no joint-state read on the 1 kHz physics step
        moment = p.closer_moment(self.angle)
        # the door opens about -side z: the closing moment is about +side z, in the world frame
        pb.applyExternalTorque(
            self.body,
            self.HINGE,
            torqueObj=[0.0, 0.0, p.side * moment],
            flags=pb.WORLD_FRAME,
            physicsClientId=self.client,
        )

    def reset(self, angle: float = 0.0) -> None:
        """Put the door at ``angle`` (rad, 0 = closed) at rest."""
        pb.resetJointState(self.body, self.HINGE, angle, 0.0, physicsClientId=self.client)

    @property
    def angle(self) -> float:
        """Door angle rho, rad (0 = closed, positive = open towards +x)."""
        return float(pb.getJointState(self.body, self.HINGE, physicsClientId=self.client)[0])

    @property
    def velocity(self) -> float:
        """Door angular velocity, rad/s."""
        return float(pb.getJointState(self.body, self.HINGE, physicsClientId=self.client)[1])

    def knob_position(self) -> np.ndarray:
        """World position of the knob K (on the door face), m."""
        rho = self.angle
        r, h = self.params.knob_radius, self.params.knob_height
        return np.array([r * math.sin(rho), self.params.side * r * math.cos(rho), h])

    def knob_local(self) -> np.ndarray:
        """Knob K in the panel link frame (the hinge frame), m."""
        return self._knob_local.copy()

    def outward_normal(self) -> np.ndarray:
        """Unit normal of the door face carrying the knob (+x when closed), world frame."""
        rho = self.angle
        return np.array([math.cos(rho), -self.params.side * math.sin(rho), 0.0])

    def panel_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World pose of the panel link frame: (position, quaternion xyzw)."""
        state = pb.getLinkState(
            self.body, self.HINGE, computeForwardKinematics=True, physicsClientId=self.client
        )
        return np.array(state[4]), np.array(state[5])

    def apply_knob_force(self, force: np.ndarray) -> None:
        """Apply a world-frame force (N) at the knob for the next step only."""
        pb.applyExternalForce(
            self.body,
            self.HINGE,
            forceObj=list(map(float, force)),
            posObj=list(map(float, self.knob_position())),
            flags=pb.WORLD_FRAME,
            physicsClientId=self.client,
        )

    def pull(self, force: float) -> None:
        """Pull the knob with ``force`` N along the door's outward normal, for one step.

        Its moment about the hinge is F r, the pull torque of (5.1).
        """
        self.apply_knob_force(force * self.outward_normal())
