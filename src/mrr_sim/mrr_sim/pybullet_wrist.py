"""The DAUJ wrist in the PyBullet sim: two motor modules coupled to wrist_yaw / wrist_pitch.

The two motors (``wrist_m1`` = theta1, ``wrist_m3`` = theta3 of ch. 4) are the dynamic degrees
of freedom: each is a 1-DoF :class:`mrr_sim.joint_plant.JointPlant` (rotor inertia, the module
class's truth friction, hard stops) that its emulated firmware drives by torque. The wrist's
output follows them through the DAUJ kinematics of :mod:`mrr_wrist.dauj`:

    module angles q -> motor angles theta = q + MOTOR_ZERO -> (pitch, yaw) by (4-11)..(4-15)
    -> (wrist_yaw, wrist_pitch) URDF joints (``dauj_to_arm_joints``)

and PyBullet holds the two URDF joints on that output with a stiff position motor (the
mechanism). The torque that motor needs is the load of the arm on the wrist (gravity, the
grasp, inertia); it goes back to the motors by the principle of virtual work, eq. (4-28),
[tau1, tau3] = J1^T J2^T [tau_pitch, tau_yaw], which stays finite at the straight wrist where
(4-30) is singular (DIGEST erratum 4). The load is applied one physics step late (1 ms).

The simpler documented alternative, ``WorldParams(wrist="identity")``, lets motor k drive URDF
joint k (wrist_m1 -> wrist_yaw, wrist_m3 -> wrist_pitch) angle for angle and torque for torque.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb

from mrr_sim.joint_friction import JointFriction, module_friction
from mrr_sim.joint_plant import JointPlant
from mrr_sim.module_sim_node import PLANT_INERTIA
from mrr_sim.sim_errors import SimConfigError
from mrr_wrist import dauj

#: Force limit of the position motor that makes the URDF wrist joints follow the DAUJ, N·m.
MECHANISM_TORQUE = 2000.0
#: Hard stops of the motors beyond the module's position limits, rad.
HARD_STOP_MARGIN = math.radians(8.0)
#: Inertia of the wrist mechanism seen by each motor in the 1-DoF model, kg·m² (the arm's
#: links are in PyBullet; their inertia reaches the motors through the reflected load).
MECHANISM_INERTIA = 0.002


class DaujWrist:
    """Two DAUJ motor plants driving the URDF joints ``wrist_yaw`` and ``wrist_pitch``.

    Args:
        client: PyBullet client.
        body: the arm's body id.
        yaw_index: PyBullet joint index of ``wrist_yaw``.
        pitch_index: PyBullet joint index of ``wrist_pitch``.
        module_class: class of the two motor modules ("large"/"mrr2"): rotor inertia, friction.
        limits: (lower, upper) of the motor modules, rad.
        joint_friction: give the motors their truth friction.
        phi: inclination angle of the oblique joint, rad (``mrr_wrist.dauj.DEFAULT_PHI``).
    """

    def __init__(
        self,
        client: int,
        body: int,
        yaw_index: int,
        pitch_index: int,
        *,
        module_class: str,
        limits: tuple[float, float],
        joint_friction: bool = True,
        phi: float = dauj.DEFAULT_PHI,
    ) -> None:
        self.client = client
        self.body = body
        self.indices = [yaw_index, pitch_index]
        self.phi = dauj.validate_phi(phi)
        rotor = PLANT_INERTIA[module_class][0]
        self.motors = [
            JointPlant(
                rotor,
                MECHANISM_INERTIA,
                JointFriction(module_friction(module_class)) if joint_friction else None,
                external_torque=0.0,
                hard_stop_min=limits[0] - HARD_STOP_MARGIN,
                hard_stop_max=limits[1] + HARD_STOP_MARGIN,
            )
            for _ in range(2)
        ]
        self.load = np.zeros(2)  # torques the mechanism motor applied to (yaw, pitch), N·m

    # ------------------------------------------------------------------ kinematics
    def joints_from_modules(self, q1: float, q3: float) -> tuple[float, float]:
        """Module angles (rad) -> (wrist_yaw, wrist_pitch) joint angles, rad."""
        theta1, theta3 = dauj.module_to_motor_angles(q1, q3)
        pitch, yaw = dauj.forward(theta1, theta3, self.phi)
        return dauj.dauj_to_arm_joints(pitch, yaw)

    def modules_from_joints(self, wrist_yaw: float, wrist_pitch: float) -> tuple[float, float]:
        """(wrist_yaw, wrist_pitch) joint angles (rad) -> module angles, rad.

        Raises:
            SimConfigError: the direction is outside the DAUJ's workspace.
        """
        pitch, yaw = dauj.arm_joints_to_dauj(wrist_yaw, wrist_pitch)
        try:
            theta1, theta3 = dauj.inverse(pitch, yaw, self.phi)
        except dauj.OutOfWorkspace as exc:
            raise SimConfigError(f"wrist pose out of the DAUJ workspace: {exc}") from exc
        q1, q3 = dauj.motor_to_module_angles(theta1, theta3)
        # Module angles near zero at the straight wrist: wrap each to (-pi, pi].
        return (math.remainder(q1, 2 * math.pi), math.remainder(q3, 2 * math.pi))

    def _joint_rates(self) -> tuple[float, float]:
        theta1, theta3 = dauj.module_to_motor_angles(*(m.position for m in self.motors))
        pitch_rate, yaw_rate = dauj.output_velocities(
            theta1, theta3, self.motors[0].velocity, self.motors[1].velocity, self.phi
        )
        return dauj.dauj_to_arm_joints(pitch_rate, yaw_rate)

    # ------------------------------------------------------------------ stepping
    def reset(self, wrist_yaw: float, wrist_pitch: float) -> None:
        """Put the motors where the URDF joints are, at rest, with no load."""
        q1, q3 = self.modules_from_joints(wrist_yaw, wrist_pitch)
        for motor, q in zip(self.motors, (q1, q3), strict=True):
            motor.position, motor.velocity, motor.acceleration = q, 0.0, 0.0
            motor.friction_torque = 0.0
            motor.apply(0.0, True)
        self.load = np.zeros(2)

    def before_physics(self, dt: float) -> None:
        """Integrate the motors under the last reflected load; drive the URDF joints."""
        theta1, theta3 = dauj.module_to_motor_angles(*(m.position for m in self.motors))
        pitch_load, yaw_load = dauj.arm_joints_to_dauj(float(self.load[0]), float(self.load[1]))
        # The mechanism motor applied `load` to hold the links: the motors must supply it, so
        # the environment loads them with the opposite, mapped by (4-28).
        tau1, tau3 = dauj.motor_torques(theta1, theta3, pitch_load, yaw_load, self.phi)
        self.motors[0].external_torque = -tau1
        self.motors[1].external_torque = -tau3
        for motor in self.motors:
            motor.step(dt)
        targets = self.joints_from_modules(*(m.position for m in self.motors))
        rates = self._joint_rates()
        pb.setJointMotorControlArray(
            self.body,
            self.indices,
            pb.POSITION_CONTROL,
            targetPositions=list(targets),
            targetVelocities=list(rates),
            forces=[MECHANISM_TORQUE, MECHANISM_TORQUE],
            positionGains=[0.8, 0.8],
            velocityGains=[1.0, 1.0],
            physicsClientId=self.client,
        )

    def after_physics(self, applied: tuple[float, float]) -> None:
        """Record the torques the mechanism motor applied to (wrist_yaw, wrist_pitch), N·m."""
        self.load = np.array(applied, dtype=float)
