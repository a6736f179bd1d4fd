"""The DAUJ wrist in the PyBullet sim: two motor modules coupled to wrist_yaw / wrist_pitch.

The two motors (``wrist_m1`` = theta1, ``wrist_m3`` = theta3 of ch. 4) are the dynamic degrees
of freedom: each is a 1-DoF :class:`mrr_sim.joint_plant.JointPlant` (rotor inertia, the module
class's truth friction, hard stops) that its emulated firmware drives by torque. The wrist's
output follows them through the DAUJ kinematics of :mod:`mrr_wrist.dauj`:

    module angles q -> motor angles theta = q + MOTOR_ZERO -> (pitch, yaw) by (4-11)..(4-15)
    -> (wrist_yaw, wrist_pitch) URDF joints (``dauj_to_arm_joints``)

The mechanism between them is a stiff, damped transmission (the gear train of the DAUJ is not
rigid either): in the URDF joints' coordinates it applies

    tau_c = K (f(theta) - q_w) + B (J2 J1 theta_dot - q_w_dot)

to the two URDF joints and, by the principle of virtual work (4-28), [tau1, tau3] =
-J1^T J2^T tau_c to the motors. (4-28) stays finite at the straight wrist where (4-30) is
singular (J2 J1 loses rank at beta = 0, which the thesis does not note); there the motors'
common rotation, which does not move the output, meets no spring, as in the real mechanism.

Why a compliant transmission and not a rigid one: both sides are integrated one step at a time,
each under the coupling torque of the start of the step. The rigid coupling this replaced (the
output held on f(theta) by a stiff PyBullet position motor, the motors loaded one step late by
what it applied) is unstable when the motors are lighter than the arm they carry through the
grasp, as they were while the modules' torque loop cancelled their rotor inertia: without
friction the motors ran away at 13 Hz, with it they stick-slipped in turn and put 12-15 N of
internal force on the knob (``mrr_supervisor/benchmarks/knob_force_study.py``). A spring couples
by position, which is stable for any inertia ratio while sqrt(K / J) dt stays well below 2 on
each side. Against a spring the torque loop must leave the rotor inertia to the joint (as
``mrr_sim.module_firmware`` now does): cancelling it leaves an integral torque loop on a lightly
damped spring-mass, J s^3 + B s^2 + K s + k K = 0, stable only while B > J k.

The simpler documented alternative, ``WorldParams(wrist="identity")``, lets motor k drive URDF
joint k (wrist_m1 -> wrist_yaw, wrist_m3 -> wrist_pitch) angle for angle and torque for torque.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pybullet as pb
from mrr_model.modules import module_class as module_class_model

from mrr_sim.bullet_inertia import present_mass_matrix
from mrr_sim.joint_friction import JointFriction, module_friction
from mrr_sim.joint_plant import JointPlant
from mrr_sim.sim_errors import SimConfigError
from mrr_wrist import dauj

#: Stiffness of the DAUJ transmission in the URDF joints' coordinates, N·m/rad (a small harmonic
#: drive and its gear train: 1e3..1e4). With the wrist links' 4-5e-3 kg·m² about their axes,
#: sqrt(K / J) dt = 0.7 at the sim's 1 ms step.
TRANSMISSION_STIFFNESS = 2000.0
#: Damping of the transmission, N·m·s/rad: about 0.2 of critical on the wrist links with the
#: gripper roll's rotor (0.05 kg·m²) outboard; B dt / J stays below 2 on the lightest side.
TRANSMISSION_DAMPING = 6.0
#: Stability bounds of the explicit transmission at the physics step dt, on the inertia J the
#: link sees about its joint: omega dt = sqrt(K / J) dt and B dt / J. A wrist with nothing
#: outboard (no gripper roll) has J ~ 1e-3 kg·m², where the nominal K and B above diverge.
STIFFNESS_STEP_BOUND = 0.65
DAMPING_STEP_BOUND = 1.2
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
        rotor = module_class_model(module_class).rotor_inertia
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
        self.load = np.zeros(2)  # transmission torque on (wrist_yaw, wrist_pitch), N·m
        self.stiffness = np.full(2, TRANSMISSION_STIFFNESS)  # per (yaw, pitch), N·m/rad
        self.damping = np.full(2, TRANSMISSION_DAMPING)  # N·m·s/rad

    def fit_transmission(self, dt: float) -> None:
        """Lower K and B where the links are too light for the explicit step ``dt``.

        The inertia each URDF joint sees (the diagonal of the arm's joint-space mass matrix
        at the present pose, outboard links and rotors included) bounds the stiffness to
        (STIFFNESS_STEP_BOUND / dt)² J and the damping to DAMPING_STEP_BOUND J / dt. On the
        thesis arm neither binds (J = 5.1e-3 and 5.4e-2 kg·m² at its start, with the gripper
        roll); a wrist at the end of the chain is softer than the nominal transmission
        instead of diverging.
        """
        movable, _, mass = present_mass_matrix(self.client, self.body)
        inertia = np.array([mass[movable.index(i), movable.index(i)] for i in self.indices])
        self.stiffness = np.minimum(
            TRANSMISSION_STIFFNESS, (STIFFNESS_STEP_BOUND / dt) ** 2 * inertia
        )
        self.damping = np.minimum(TRANSMISSION_DAMPING, DAMPING_STEP_BOUND * inertia / dt)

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

    def before_physics(
        self, dt: float, positions: Sequence[float], velocities: Sequence[float]
    ) -> None:
        """Apply the transmission torque to both sides and integrate the motors over ``dt``.

        Args:
            dt: the physics step, s.
            positions: (wrist_yaw, wrist_pitch) now, rad (the world has just read them).
            velocities: their rates, rad/s.
        """
        theta1, theta3 = dauj.module_to_motor_angles(*(m.position for m in self.motors))
        targets = np.array(self.joints_from_modules(*(m.position for m in self.motors)))
        rates = np.array(self._joint_rates())
        self.load = self.stiffness * (targets - np.asarray(positions)) + (
            self.damping * (rates - np.asarray(velocities))
        )
        pitch_load, yaw_load = dauj.arm_joints_to_dauj(float(self.load[0]), float(self.load[1]))
        # The transmission pushes the links with `load`; the motors feel the reaction, mapped
        # by virtual work (4-28).
        tau1, tau3 = dauj.motor_torques(theta1, theta3, pitch_load, yaw_load, self.phi)
        self.motors[0].external_torque = -tau1
        self.motors[1].external_torque = -tau3
        for motor in self.motors:
            motor.step(dt)
        pb.setJointMotorControlArray(
            self.body,
            self.indices,
            pb.TORQUE_CONTROL,
            forces=[float(self.load[0]), float(self.load[1])],
            physicsClientId=self.client,
        )
