"""The door task's pull strategies (``OpenDoor.strategy``), one class each behind one interface.

:class:`~mrr_supervisor.door_task.DoorTask` runs the stages of thesis 5.3.1; during ``PULL`` it
asks its strategy, chosen by name from :data:`STRATEGIES`, for the joints' working modes, sets
the strategy up once the joints are in them (:meth:`PullStrategy.begin`, once per pull segment:
the first pull and each pull after a repositioning) and asks it every cycle for the commands
(:meth:`PullStrategy.command`). Progress, repositioning and the end of the pull are the task's.

* ``force`` (:class:`ForcePull`): every joint TORQUE, tau = J_b^T F_b + g - D q_dot (5.4),
  (5.5) with F_b = [0, -F, 0, 0, 0, 0] (5.1); F ramps in, or comes from the pull-speed
  regulator;
* ``multimode`` (:class:`MultimodePull`): thesis 6.4, one joint POSITION moving at a set speed
  in the sense that pulls the knob, every other joint PASSIVE;
* ``position`` (:class:`PositionPull`): the baseline, every joint POSITION along the arc of an
  assumed radius, by IK;
* ``adaptive`` (:class:`AdaptivePull`): the literature's radius-free baseline (Karayiannidis et
  al., "Open Sesame!"), every joint TORQUE with the force law of ``force``, pulling along a
  tangent estimated online from the tool's velocity, its radial force driven to zero.

Pure code: no rclpy, nothing blocks.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from mrr_protocol.codec import Mode

from mrr_supervisor.door_task import (
    MULTIMODE_DEFAULT_ACTIVE_JOINT,
    DoorGoal,
    DoorTaskConfig,
)
from mrr_supervisor.exceptions import ConfigError, PullAborted, UnknownStrategy
from mrr_supervisor.force_control import (
    PULL_AXIS_TOOL,
    ForceController,
    PullForceRegulator,
    default_damping,
    door_pull_wrench,
    pull_speed,
)
from mrr_supervisor.ik import IkOptions, solve_ik
from mrr_supervisor.model import ArmModel, FloatArray, KinematicsSample

#: The adaptive strategy's tangent estimate turns at most this fast, rad/s (a door opened at
#: 5 cm/s at a 0.45 m knob turns at 0.11 rad/s).
ADAPTIVE_MAX_TURN_RATE = 0.5
#: Time constant of the low-pass on the tool velocity the adaptive estimate learns from, s.
ADAPTIVE_VELOCITY_FILTER = 0.05
#: Knob speed along the pull below which a pull at the ceiling counts as not moving, m/s
#: (a tenth of the task's default pull speed).
CEILING_SPEED = 0.005


@dataclass(frozen=True)
class PullCommand:
    """What a strategy commands in one pull cycle; None leaves the task's default.

    Attributes:
        task_torque: TORQUE joints: torque on top of the gravity feed-forward, N·m per joint.
        wrench: the commanded body wrench of ``tool`` [f; m], N and N·m (feedback only).
        position_target: POSITION joints: setpoint per joint, rad (the others hold).
    """

    task_torque: FloatArray | None = None
    wrench: FloatArray | None = None
    position_target: FloatArray | None = None


class PullStrategy(ABC):
    """How the door is pulled: modes, set-up per pull segment, and each cycle's commands.

    Args:
        model: the arm.
        goal: the task's goal (validated by :meth:`check_goal`).
        config: the task's settings.
    """

    #: The strategy's name, as ``OpenDoor.strategy`` gives it.
    name: ClassVar[str]

    def __init__(self, model: ArmModel, goal: DoorGoal, config: DoorTaskConfig) -> None:
        self.model = model
        self.goal = goal
        self.config = config

    @classmethod
    def check_goal(cls, goal: DoorGoal) -> None:
        """Reject goal fields this strategy cannot use.

        Raises:
            ConfigError: ``active_joint`` is set (only the multimode strategy has one).
        """
        if goal.active_joint:
            raise ConfigError(f"active_joint is only for the multimode strategy ({cls.name})")

    @classmethod
    @abstractmethod
    def pull_modes(cls, joint_names: Sequence[str], active_joint: str) -> dict[str, Mode]:
        """The working mode of each joint during ``PULL``.

        Args:
            joint_names: the arm's joints.
            active_joint: the multimode strategy's ACTIVE joint (the others ignore it).
        """

    @abstractmethod
    def begin(self, sample: KinematicsSample, door_angle: float, grasp_q: FloatArray) -> None:
        """Set up a pull segment, at its first cycle with every joint in its mode.

        Args:
            sample: the arm's kinematics at the measured q.
            door_angle: the door angle estimate at the segment's start, rad.
            grasp_q: the joint positions at the grasp, rad.

        Raises:
            PullAborted: the strategy cannot pull from here.
        """

    @abstractmethod
    def command(
        self,
        sample: KinematicsSample,
        qdot: FloatArray,
        t: float,
        now: float,
        hold: FloatArray | None,
        *,
        wrench_estimate: FloatArray,
    ) -> PullCommand:
        """This cycle's commands.

        Args:
            sample: the arm's kinematics at the measured q.
            qdot: measured joint velocities, rad/s.
            t: time since the segment's modes were confirmed, s.
            now: the cycle's time, s.
            hold: the joint positions captured at the segment's first cycle, rad (None: not
                yet captured).
            wrench_estimate: the wrench the arm applies at ``tool`` from the modules' torque
                sensors, in ``tool`` (:func:`~mrr_supervisor.force_control.estimate_tool_wrench`).

        Raises:
            PullAborted: the strategy cannot go on pulling.
        """


class ForcePull(PullStrategy):
    """Every joint TORQUE: the force law tau = J_b^T F_b + g - D q_dot, (5.4) and (5.5).

    The pull F of (5.1) ramps in over ``force_ramp_time`` to the goal's force, or, with
    ``pull_speed`` > 0, is the least force up to the goal's that keeps the knob moving at that
    speed (:class:`~mrr_supervisor.force_control.PullForceRegulator`).
    """

    name = "force"

    def __init__(self, model: ArmModel, goal: DoorGoal, config: DoorTaskConfig) -> None:
        super().__init__(model, goal, config)
        self._controller: ForceController | None = None
        self._regulator: PullForceRegulator | None = None
        self._last_cycle: float | None = None
        #: since when the pull has been at the goal's force with the knob not moving (s)
        self._at_ceiling_since: float | None = None

    @classmethod
    def pull_modes(cls, joint_names: Sequence[str], active_joint: str) -> dict[str, Mode]:
        """Every joint TORQUE."""
        return dict.fromkeys(joint_names, Mode.TORQUE)

    def begin(self, sample: KinematicsSample, door_angle: float, grasp_q: FloatArray) -> None:
        """The force law at the first pull (damping at the grasp posture); later, a restart."""
        self._last_cycle = None
        self._at_ceiling_since = None
        if self._controller is None:
            damping = default_damping(self.model, grasp_q, self.config.damping_time_constant)
            for name, value in self.config.damping.items():
                damping[self.model.joint_index(name)] = value
            self._controller = ForceController(
                self.model,
                damping,
                self.model.effort_limits * self.config.torque_limit_fraction,
            )
            if self.config.pull_speed > 0.0:
                self._regulator = PullForceRegulator(
                    self.config.pull_speed,
                    self.goal.pull_force,
                    self.config.pull_speed_ki,
                    self.config.pull_speed_kp,
                )
        elif self._regulator is not None:
            self._regulator.restart()

    def command(
        self,
        sample: KinematicsSample,
        qdot: FloatArray,
        t: float,
        now: float,
        hold: FloatArray | None,
        *,
        wrench_estimate: FloatArray,
    ) -> PullCommand:
        """The joint torques of the force law and the wrench they command."""
        c = self.config
        assert self._controller is not None
        last = self._last_cycle
        dt = 0.0 if last is None else now - last
        self._last_cycle = now
        speed = self._pull_speed(sample, qdot, dt)
        if self._regulator is not None:
            force = self._regulator.update(speed, dt)
        else:
            ramp = min(1.0, t / c.force_ramp_time) if c.force_ramp_time > 0 else 1.0
            force = self.goal.pull_force * ramp
        self._check_ceiling(force, speed, now)
        wrench = self._pull_wrench(force, sample, wrench_estimate, dt)
        terms = self._controller.compute(sample.q, qdot, wrench, sample)
        return PullCommand(task_torque=terms.tau - terms.gravity, wrench=wrench * terms.task_scale)

    def _pull_speed(self, sample: KinematicsSample, qdot: FloatArray, dt: float) -> float:
        """The knob's speed along the pull, m/s: along the tool's pull axis."""
        return pull_speed(sample, qdot)

    def _pull_wrench(
        self, force: float, sample: KinematicsSample, wrench_estimate: FloatArray, dt: float
    ) -> FloatArray:
        """The body wrench of (5.1) with pull ``force``: along -y of ``tool``."""
        return door_pull_wrench(force)

    def _check_ceiling(self, force: float, speed: float, now: float) -> None:
        """Abort when the whole goal force has not moved the knob for ``ceiling_time``.

        A door whose quasi-static need, (M_f + closer moment) / r by (5.2), is above the goal's
        ``pull_force`` cannot be opened within it: a legitimate failure, said as such at once
        instead of after ``stall_timeout``.

        Raises:
            PullAborted: the ceiling held the knob still for ``ceiling_time``.
        """
        limit = self.config.ceiling_time
        ceiling = self.goal.pull_force
        if limit <= 0.0 or force < ceiling * (1.0 - 1e-9) or not speed < CEILING_SPEED:
            self._at_ceiling_since = None
            return
        if self._at_ceiling_since is None:
            self._at_ceiling_since = now
        elif now - self._at_ceiling_since >= limit:
            raise PullAborted(
                f"the door needs more than the pull ceiling: {ceiling:.1f} N (the goal's "
                f"pull_force_n) held it for {now - self._at_ceiling_since:.1f} s with the knob "
                f"at {1000.0 * speed:.1f} mm/s; its friction and closer need more at this "
                "radius"
            )


class AdaptivePull(ForcePull):
    """The radius-free baseline of the literature, in TORQUE with the force law of ``force``.

    Karayiannidis, Smith, Viña, Ögren and Kragic, "'Open Sesame!' Adaptive force/velocity
    control for opening unknown doors" (IROS 2012) and "An adaptive control approach for
    opening doors and drawers under uncertainties" (T-RO 2016). Their method, in the plane of
    the door's motion:

    * the end effector's velocity v is tangent to the knob's arc (a revolute joint allows no
      radial velocity), so an estimate of the radial direction r is corrected by the measured
      velocity's component along it; the tangent t is r turned by 90 deg;
    * the motion is commanded along the estimated tangent, and a force loop along the estimated
      radial direction drives the measured radial force to a small desired value.

    Their robots were velocity controlled: they command a tangential velocity and put the force
    loop inside the velocity reference. This arm is torque controlled, so here (departures,
    also in doc/doors.md):

    * the tangential command is a force, the pull of ``force`` with the same ramp or pull-speed
      regulator, ceiling and limits; the speed regulated is the knob's along the estimate;
    * the update law is a gradient law on the tangent itself, with t the estimate (unit and
      horizontal in ``mrr_base``) and v the tool's horizontal velocity,

          t_dot = gamma (I - t t^T) v (v^T t),

      the gradient of (t^T v)^2 / 2 on the unit circle: it turns t toward the line of v at a
      rate gamma |v|^2, so it stops learning when the knob stops (the papers scale theirs by
      the commanded speed instead);
    * three guards a torque-controlled arm needs, because its tool also moves the way it is
      pushed (into the grip's compliance), so the velocity can echo the commanded force: v
      is low-passed over ``ADAPTIVE_VELOCITY_FILTER``, the estimate learns only while the
      knob moves the way it is pulled (v^T t > 0), and it turns at most
      ``ADAPTIVE_MAX_TURN_RATE``. Without them, a transient turned the estimate by 90 deg in
      a few cycles on a 1 m door, and the arm pushed the door shut;
    * the radial force is the measured one from the joints' torque sensors (they had a wrist
      force sensor), f_r = r^T f, and the loop is integral only: F_r <- F_r - k_r f_r dt,
      clamped to half the pull ceiling; the desired radial force is zero;
    * the first estimate is the door's normal at the grasp (the tool's pull axis, as the knob
      pose gives it), and between pull segments the estimate is carried in ``tool``
      coordinates across the repositioning, which moves the base.

    The moment commanded is zero, as in ``force``.
    """

    name = "adaptive"

    def __init__(self, model: ArmModel, goal: DoorGoal, config: DoorTaskConfig) -> None:
        super().__init__(model, goal, config)
        #: the tangent estimate: unit, horizontal, in ``mrr_base``
        self.tangent = np.zeros(3)
        #: the same in ``tool`` coordinates at the last cycle (carried across a repositioning)
        self._tangent_tool: FloatArray | None = None
        #: the radial force loop's integral, N
        self.radial_force = 0.0
        #: the tool's horizontal velocity in ``mrr_base``, low-passed, m/s
        self._velocity = np.zeros(3)

    def begin(self, sample: KinematicsSample, door_angle: float, grasp_q: FloatArray) -> None:
        """The force law as in ``force``; the tangent estimate from the last, or the normal."""
        super().begin(sample, door_angle, grasp_q)
        R = sample.tool_pose[:3, :3]
        tool_axis = PULL_AXIS_TOOL if self._tangent_tool is None else self._tangent_tool
        tangent = _horizontal_unit(R @ tool_axis)
        if tangent is None:
            raise PullAborted("adaptive: the pull axis is vertical in this posture")
        self.tangent = tangent
        self.radial_force = 0.0
        self._velocity = np.zeros(3)

    def _pull_speed(self, sample: KinematicsSample, qdot: FloatArray, dt: float) -> float:
        """Update the tangent estimate from the tool's velocity; the speed along it, m/s.

        In the angle phi of t: phi_dot = gamma (v^T t) (t x v)_z, the update law above, with v
        low-passed over ``ADAPTIVE_VELOCITY_FILTER``, only while v^T t > 0 (the knob moving
        the way it is pulled), and phi_dot limited to ``ADAPTIVE_MAX_TURN_RATE``.
        """
        R = sample.tool_pose[:3, :3]
        v = R @ (sample.body_jacobian @ qdot)[:3]
        v[2] = 0.0
        if dt > 0.0:
            self._velocity += (dt / (ADAPTIVE_VELOCITY_FILTER + dt)) * (v - self._velocity)
        t, vf = self.tangent, self._velocity
        along = float(t @ vf)
        if along > 0.0:
            across = float(t[0] * vf[1] - t[1] * vf[0])
            limit = ADAPTIVE_MAX_TURN_RATE * dt
            turn = float(np.clip(self.config.adaptive_gain * along * across * dt, -limit, limit))
            c, s = math.cos(turn), math.sin(turn)
            self.tangent = np.array([c * t[0] - s * t[1], s * t[0] + c * t[1], 0.0])
        self._tangent_tool = R.T @ self.tangent
        return float(self.tangent @ v)

    def _pull_wrench(
        self, force: float, sample: KinematicsSample, wrench_estimate: FloatArray, dt: float
    ) -> FloatArray:
        """``force`` along the tangent estimate, the radial loop's force across it, in ``tool``."""
        R = sample.tool_pose[:3, :3]
        radial = np.cross(np.array([0.0, 0.0, 1.0]), self.tangent)
        measured = float(radial @ (R @ wrench_estimate[:3]))
        limit = 0.5 * self.goal.pull_force
        self.radial_force = float(
            np.clip(
                self.radial_force - self.config.adaptive_radial_gain * measured * dt,
                -limit,
                limit,
            )
        )
        wrench = np.zeros(6)
        wrench[:3] = R.T @ (force * self.tangent + self.radial_force * radial)
        return wrench


def _horizontal_unit(vector: FloatArray) -> FloatArray | None:
    """``vector`` with its z dropped, made unit; None when it is (nearly) vertical."""
    flat = np.array([vector[0], vector[1], 0.0])
    norm = float(np.linalg.norm(flat))
    return None if norm < 1e-6 else flat / norm


class MultimodePull(PullStrategy):
    """Thesis 6.4: one joint POSITION at ``multimode_joint_speed``, every other joint PASSIVE.

    The ACTIVE joint turns in the sense in which it pulls the tool straight back (-y_tool)
    without turning it, taken at the start of each pull segment; the PASSIVE joints follow the
    knob, carrying gravity only.

    Raises:
        ConfigError: the goal's ``active_joint`` is not a joint of the arm.
    """

    name = "multimode"

    def __init__(self, model: ArmModel, goal: DoorGoal, config: DoorTaskConfig) -> None:
        super().__init__(model, goal, config)
        self.active_joint = goal.active_joint or MULTIMODE_DEFAULT_ACTIVE_JOINT
        self._active_index = model.joint_index(self.active_joint)
        self._sign = 0.0

    @classmethod
    def check_goal(cls, goal: DoorGoal) -> None:
        """Every goal will do (``active_joint`` "" is the thesis default)."""

    @classmethod
    def pull_modes(cls, joint_names: Sequence[str], active_joint: str) -> dict[str, Mode]:
        """The ACTIVE joint POSITION, every other PASSIVE."""
        return {j: Mode.POSITION if j == active_joint else Mode.PASSIVE for j in joint_names}

    def begin(self, sample: KinematicsSample, door_angle: float, grasp_q: FloatArray) -> None:
        """The sense in which the ACTIVE joint pulls the knob, from the body Jacobian."""
        # The joint motion that pulls the tool straight back (-y_tool) without turning it.
        twist = np.zeros(6)
        twist[:3] = PULL_AXIS_TOOL
        dq = np.linalg.lstsq(sample.body_jacobian, twist, rcond=1e-6)[0]
        a = self._active_index
        if abs(dq[a]) < 1e-3 * np.max(np.abs(dq)):
            raise PullAborted(
                f"multimode: joint '{self.active_joint}' cannot pull the knob in this "
                "posture (it does not move the tool along the pull axis)",
                self.active_joint,
            )
        self._sign = float(np.sign(dq[a]))

    def command(
        self,
        sample: KinematicsSample,
        qdot: FloatArray,
        t: float,
        now: float,
        hold: FloatArray | None,
        *,
        wrench_estimate: FloatArray,
    ) -> PullCommand:
        """The held posture with the ACTIVE joint moved on by its speed times ``t``."""
        a = self._active_index
        target = hold.copy() if hold is not None else sample.q.copy()
        lim = self.model.limits[a]
        target[a] = float(
            np.clip(
                target[a] + self._sign * self.config.multimode_joint_speed * t,
                lim.lower,
                lim.upper,
            )
        )
        return PullCommand(position_target=target)


class PositionPull(PullStrategy):
    """The baseline: every joint POSITION, the tool along the arc of ``radius_estimate``.

    At the start of each segment the pivot is put ``radius_estimate`` from the tool along its
    horizontal x axis, on the ``hinge_side``; the tool pose turned about it at
    ``position_door_rate`` (to 1 deg past the target) is tracked by IK.
    """

    name = "position"

    def __init__(self, model: ArmModel, goal: DoorGoal, config: DoorTaskConfig) -> None:
        super().__init__(model, goal, config)
        self._arc: tuple[FloatArray, FloatArray, float] | None = None
        self._q_cmd: FloatArray | None = None

    @classmethod
    def check_goal(cls, goal: DoorGoal) -> None:
        """The baseline needs the radius it assumes, and has no ACTIVE joint.

        Raises:
            ConfigError: ``radius_estimate`` is not > 0, or ``active_joint`` is set.
        """
        if not goal.radius_estimate > 0.0:
            raise ConfigError("the position strategy needs radius_estimate > 0 m")
        super().check_goal(goal)

    @classmethod
    def pull_modes(cls, joint_names: Sequence[str], active_joint: str) -> dict[str, Mode]:
        """Every joint POSITION."""
        return dict.fromkeys(joint_names, Mode.POSITION)

    def begin(self, sample: KinematicsSample, door_angle: float, grasp_q: FloatArray) -> None:
        """The arc of this segment: the tool pose, the assumed pivot and the door angle."""
        g0 = sample.tool_pose
        x_axis = g0[:3, 0].copy()
        x_axis[2] = 0.0
        x_axis /= np.linalg.norm(x_axis)
        pivot = g0[:3, 3] + self.config.hinge_side * self.goal.radius_estimate * x_axis
        pivot[2] = 0.0
        self._arc = (g0.copy(), pivot, door_angle)
        self._q_cmd = sample.q.copy()

    def command(
        self,
        sample: KinematicsSample,
        qdot: FloatArray,
        t: float,
        now: float,
        hold: FloatArray | None,
        *,
        wrench_estimate: FloatArray,
    ) -> PullCommand:
        """The tool pose on the arc of the estimated radius, by IK."""
        assert self._arc is not None and self._q_cmd is not None
        g0, pivot, angle0 = self._arc
        commanded = min(
            self.goal.target_angle + math.radians(1.0), angle0 + self.config.position_door_rate * t
        )
        turn = self.config.hinge_side * (commanded - angle0)
        Rz = np.array(
            [
                [math.cos(turn), -math.sin(turn), 0.0],
                [math.sin(turn), math.cos(turn), 0.0],
                [0.0, 0.0, 1.0],
            ]
        )
        target = np.eye(4)
        target[:3, :3] = Rz @ g0[:3, :3]
        target[:3, 3] = pivot + Rz @ (g0[:3, 3] - pivot)
        result = solve_ik(self.model, target, self._q_cmd, IkOptions(max_iterations=15, restarts=0))
        if result.position_error > 5e-3:
            raise PullAborted(
                f"position baseline: the arc leaves the arm's workspace: {result.message}"
            )
        self._q_cmd = result.q
        return PullCommand(position_target=result.q)


#: The strategies by name (``OpenDoor.strategy``): the one place a strategy is registered.
STRATEGIES: dict[str, type[PullStrategy]] = {
    cls.name: cls for cls in (ForcePull, MultimodePull, PositionPull, AdaptivePull)
}


def strategy_class(name: str) -> type[PullStrategy]:
    """The strategy registered as ``name``.

    Raises:
        UnknownStrategy: no strategy of that name (a :class:`ConfigError`); the message lists
            the known ones.
    """
    try:
        return STRATEGIES[name]
    except KeyError:
        raise UnknownStrategy(name, list(STRATEGIES)) from None
