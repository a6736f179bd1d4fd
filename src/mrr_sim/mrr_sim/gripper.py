"""The gripper that holds the door's knob: compliant fingers, or the old rigid constraint.

Fingers with pads are not rigid. :class:`CompliantGrip` couples the tool frame to a frame on
the door by a spring and a damper in translation and in rotation:

    F = s(t) [k (p_k - p_t) + c (v_k - v_t)],    T = s(t) [k_r theta u + c_r (w_k - w_t)]

on the tool, and the opposite on the door, where p_k is the point on the door where the tool
point was at the grasp, theta u the rotation from the tool frame to the door's grasp frame and
s(t) the closing share, rising from 0 to 1 over the closing time. The force's size is capped
at s(t) times the grip force: beyond it the fingers slip, and the door's grasp point slides
towards the tool so that the spring holds exactly the grip force (Coulomb slip). The moment is
capped the same way at s(t) times the grip force times :data:`GRIP_LEVER`: beyond it the knob
turns in the fingers.

Why not a rigid constraint (:class:`RigidGrip`, still there for the study and for tests that
need it): a fixed constraint closes a rigid loop from the arm's drives through the door's
hinge. Where the drives and the hinge are stuck in friction, that loop is statically
indeterminate, and at the step where one of them breaks away the solver hands the knob the
whole difference at once: 60-86 N for one physics step at the door's breakaway, whatever the
step (0.5, 1 or 2 ms) and more the better the solver converged (Dantzig 111 N, 500 PGS
iterations 86 N, 10 iterations 33 N). With the fingers' compliance the loop is determinate
and the breakaway reaches the knob through the spring (``doc/contact.md``).

The spring is explicit: each side is integrated one physics step at a time under the force of
the start of the step, which is stable while sqrt(k / m) dt and c dt / m stay well below their
bounds on the lightest side, the tool's smallest effective mass (rotational inertia for k_r and
c_r) with every joint free. :func:`fit_to_step` lowers the gains where that mass is too small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from mrr_sim.bullet_inertia import present_mass_matrix

#: Stability bounds of the explicit grip at the physics step dt on the effective mass m (or
#: inertia) it drives: sqrt(k / m) dt and c dt / m. The stiffness's is the DAUJ transmission's;
#: the damping's was found by trial on the thesis arm's door pull, where c dt / m = 0.78
#: diverged (c = 100 N·s/m on m = 0.13 kg) and 0.39 did not: the arm's other explicit couplings
#: leave the damping less room than a lone mass's c dt / m < 2. The rotational damping c_r = 0.5
#: N·m·s/rad diverged too, though c_r dt / I = 0.1: the DAUJ transmission's own damping already
#: takes the wrist links to their bound (``mrr_sim.pybullet_wrist``), hence the default 0.1.
STIFFNESS_STEP_BOUND = 0.65
DAMPING_STEP_BOUND = 0.5
#: Lever of the fingers' hold against a moment, m: the grip holds at most grip_force times it
#: (fingers about 10 cm across a handle), beyond which it turns in the fingers.
GRIP_LEVER = 0.1


@dataclass(frozen=True)
class GripGains:
    """The compliant fingers' spring and damper.

    Attributes:
        stiffness: k, N/m.
        damping: c, N·s/m.
        rotational_stiffness: k_r, N·m/rad.
        rotational_damping: c_r, N·m·s/rad.
    """

    stiffness: float
    damping: float
    rotational_stiffness: float
    rotational_damping: float


def fit_to_step(gains: GripGains, mass: float, inertia: float, dt: float) -> GripGains:
    """The gains lowered where ``mass`` (kg) and ``inertia`` (kg·m²) are too light for ``dt``.

    Args:
        gains: the nominal gains.
        mass: the tool's smallest effective mass, kg (> 0).
        inertia: its smallest effective rotational inertia, kg·m² (> 0).
        dt: the physics step, s (> 0).
    """
    k_bound = (STIFFNESS_STEP_BOUND / dt) ** 2
    c_bound = DAMPING_STEP_BOUND / dt
    return GripGains(
        min(gains.stiffness, k_bound * mass),
        min(gains.damping, c_bound * mass),
        min(gains.rotational_stiffness, k_bound * inertia),
        min(gains.rotational_damping, c_bound * inertia),
    )


def tool_effective_inertia(
    client: int, body: int, link: int, point_in_com: tuple[float, float, float]
) -> tuple[float, float]:
    """Smallest effective mass (kg) and rotational inertia (kg·m²) of a link at a point.

    With every joint free: m = 1 / lambda_max(J_v M^-1 J_v^T), and the same with J_w. Fixed-base
    bodies only (PyBullet's Jacobian then has no base columns).
    """
    _, q, mass_matrix = present_mass_matrix(client, body)
    zeros = [0.0] * len(q)
    jv, jw = pb.calculateJacobian(
        body, link, list(point_in_com), q, zeros, zeros, physicsClientId=client
    )
    inverse = np.linalg.inv(mass_matrix)
    out = []
    for jac in (np.array(jv), np.array(jw)):
        largest = float(np.linalg.eigvalsh(jac @ inverse @ jac.T).max())
        out.append(1.0 / largest if largest > 0.0 else math.inf)
    return out[0], out[1]


def _link_state(client: int, body: int, link: int):
    return pb.getLinkState(
        body, link, computeLinkVelocity=1, computeForwardKinematics=1, physicsClientId=client
    )


def _point_velocity(state, point: np.ndarray) -> np.ndarray:
    """Velocity of a point of a link, from its centre of mass's (state[0], [6], [7]).

    v + w x (p - c) on Python floats: numpy's cross on 3-vectors cost the 1 kHz step 60 µs.
    """
    (cx, cy, cz), (vx, vy, vz), (wx, wy, wz) = state[0], state[6], state[7]
    rx, ry, rz = float(point[0]) - cx, float(point[1]) - cy, float(point[2]) - cz
    return np.array((vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx))


class _Closing:
    """The closing both grips share: a share of the hold rising from 0 to 1 over a time.

    Args:
        grip_force: the hold once closed, N.
        closing_time: how long the fingers take to close, s (0: at once).
        now: sim time of the grasp, s.
    """

    def __init__(self, grip_force: float, closing_time: float, now: float) -> None:
        self.grip_force = grip_force
        self.closing_time = closing_time
        self.start = now

    def share(self, now: float) -> float:
        """The closing's share at ``now``: 0 at the grasp, 1 once closed."""
        if self.closing_time <= 0.0:
            return 1.0
        return min(1.0, max(0.0, (now - self.start) / self.closing_time))

    def closed(self, now: float) -> bool:
        """Whether the closing is over."""
        return self.share(now) >= 1.0


class CompliantGrip(_Closing):
    """Spring-damper fingers between the tool frame and the door (the module docstring).

    Args:
        client: PyBullet client.
        arm: the arm's body; ``tool_link`` its tool link.
        door: the door's body; ``door_link`` its panel link.
        gains: spring and damper (already fitted to the step).
        grip_force: the hold once closed, N.
        closing_time: how long the fingers take to close, s (0: at once).
        now: sim time of the grasp, s.
    """

    def __init__(  # noqa: PLR0917 - the two bodies, the model and the time
        self,
        client: int,
        arm: int,
        tool_link: int,
        door: int,
        door_link: int,
        gains: GripGains,
        grip_force: float,
        closing_time: float,
        now: float,
    ) -> None:
        super().__init__(grip_force, closing_time, now)
        self.client, self.arm, self.tool_link = client, arm, tool_link
        self.door, self.door_link = door, door_link
        self.gains = gains
        tool = _link_state(client, arm, tool_link)
        panel = _link_state(client, door, door_link)
        # the door's grasp frame: where the tool frame is now, in the panel's COM frame
        self._anchor = pb.multiplyTransforms(
            *pb.invertTransform(panel[0], panel[1]), tool[4], tool[5]
        )
        self.force = np.zeros(3)  # on the tool, world frame, N
        self.torque = np.zeros(3)  # on the tool, world frame, N·m

    def apply(self, now: float) -> None:
        """Compute the grip's force and moment and apply them for the coming physics step."""
        c, g = self.client, self.gains
        share = self.share(now)
        tool = _link_state(c, self.arm, self.tool_link)
        panel = _link_state(c, self.door, self.door_link)
        p_tool = np.array(tool[4])
        p_knob, q_knob = pb.multiplyTransforms(panel[0], panel[1], *self._anchor)
        p_knob = np.array(p_knob)
        gap = p_knob - p_tool
        limit = share * self.grip_force
        elastic = share * g.stiffness * gap
        size = float(np.linalg.norm(elastic))
        slipped = size > limit and size > 0.0
        if slipped:
            # the fingers slip: the grasp point slides on the door until the spring holds
            # exactly the grip force
            p_knob = p_tool + gap * (limit / size)
            elastic = elastic * (limit / size)
        relative = _point_velocity(panel, p_knob) - _point_velocity(tool, p_tool)
        force = elastic + share * g.damping * relative
        size = float(np.linalg.norm(force))
        if size > limit and size > 0.0:
            force *= limit / size
        axis, angle = pb.getAxisAngleFromQuaternion(
            pb.getDifferenceQuaternion(tool[5], q_knob), physicsClientId=c
        )
        angle = math.remainder(angle, 2.0 * math.pi)
        moment_limit = limit * GRIP_LEVER
        if share * g.rotational_stiffness * abs(angle) > moment_limit:
            # the knob turns in the fingers: the grasp frame turns with it until the spring
            # holds exactly the limit
            kept = math.copysign(moment_limit / (share * g.rotational_stiffness), angle)
            turn = pb.getQuaternionFromAxisAngle(axis, kept - angle)
            q_knob = pb.multiplyTransforms([0, 0, 0], turn, [0, 0, 0], q_knob)[1]
            angle = kept
            slipped = True
        if slipped:  # the door's grasp frame where the slip left it, in the panel's COM frame
            self._anchor = pb.multiplyTransforms(
                *pb.invertTransform(panel[0], panel[1]), p_knob.tolist(), q_knob
            )
        spin = np.array(panel[7]) - np.array(tool[7])
        torque = share * (g.rotational_stiffness * angle * np.array(axis)
                          + g.rotational_damping * spin)  # fmt: skip
        size = float(np.linalg.norm(torque))
        if size > moment_limit and size > 0.0:
            torque *= moment_limit / size
        self.force, self.torque = force, torque
        f, t = force.tolist(), torque.tolist()
        pb.applyExternalForce(self.arm, self.tool_link, f, p_tool.tolist(), pb.WORLD_FRAME,
                              physicsClientId=c)  # fmt: skip
        pb.applyExternalForce(self.door, self.door_link, [-x for x in f], p_knob.tolist(),
                              pb.WORLD_FRAME, physicsClientId=c)  # fmt: skip
        pb.applyExternalTorque(self.arm, self.tool_link, t, pb.WORLD_FRAME, physicsClientId=c)
        pb.applyExternalTorque(
            self.door, self.door_link, [-x for x in t], pb.WORLD_FRAME, physicsClientId=c
        )

    def knob_force_size(self) -> float:
        """|force| of the last step, N."""
        f = self.force
        return math.sqrt(float(f @ f))

    def wrench_on_knob(self) -> tuple[np.ndarray, np.ndarray]:
        """(force N, moment N·m) the gripper applies to the knob in the last step, world."""
        return -self.force, -self.torque

    def remove(self) -> None:
        """Open the fingers (nothing to undo: the forces act one step at a time)."""


class RigidGrip(_Closing):
    """The old grasp: a fixed constraint whose force limit ramps up to the grip force.

    It holds the relative pose the tool and the door have at the grasp. PyBullet limits each of
    the constraint's axes, so along a diagonal the force may reach sqrt(3) times the grip force.
    """

    def __init__(  # noqa: PLR0917 - as CompliantGrip
        self,
        client: int,
        arm: int,
        tool_link: int,
        door: int,
        door_link: int,
        grip_force: float,
        closing_time: float,
        now: float,
    ) -> None:
        super().__init__(grip_force, closing_time, now)
        self.client = client
        # constraint frames are relative to each link's inertial frame (PyBullet convention)
        tool = pb.getLinkState(arm, tool_link, True, True, physicsClientId=client)
        panel = pb.getLinkState(door, door_link, True, True, physicsClientId=client)
        tool_in_com = pb.multiplyTransforms(*pb.invertTransform(tool[0], tool[1]), tool[4], tool[5])
        tool_in_door = pb.multiplyTransforms(
            *pb.invertTransform(panel[0], panel[1]), tool[4], tool[5]
        )
        self.constraint = pb.createConstraint(
            arm,
            tool_link,
            door,
            door_link,
            pb.JOINT_FIXED,
            [0.0, 0.0, 0.0],
            parentFramePosition=tool_in_com[0],
            childFramePosition=tool_in_door[0],
            parentFrameOrientation=tool_in_com[1],
            childFrameOrientation=tool_in_door[1],
            physicsClientId=client,
        )
        self._closing = closing_time > 0.0
        self._set_limit(1e-3 if self._closing else 1.0)

    def _set_limit(self, share: float) -> None:
        pb.changeConstraint(
            self.constraint, maxForce=share * self.grip_force, physicsClientId=self.client
        )

    def apply(self, now: float) -> None:
        """One step of the closing: the constraint's force limit ramps up."""
        if self._closing:
            share = self.share(now)
            self._closing = share < 1.0
            self._set_limit(max(share, 1e-3))

    def _reaction(self) -> np.ndarray:
        return np.array(pb.getConstraintState(self.constraint, physicsClientId=self.client))

    def knob_force_size(self) -> float:
        """|force| of the last step, N."""
        return float(np.linalg.norm(self._reaction()[:3]))

    def wrench_on_knob(self) -> tuple[np.ndarray, np.ndarray]:
        """(force N, moment N·m) on the knob in the last step, world.

        getConstraintState gives the constraint's force on the parent (the tool) in world axes;
        the gripper applies the opposite to the knob.
        """
        reaction = self._reaction()
        return -reaction[:3], -reaction[3:6]

    def remove(self) -> None:
        """Remove the constraint."""
        pb.removeConstraint(self.constraint, physicsClientId=self.client)
