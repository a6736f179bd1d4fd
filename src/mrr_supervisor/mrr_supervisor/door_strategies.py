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
  assumed radius, by IK.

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
    ) -> PullCommand:
        """This cycle's commands.

        Args:
            sample: the arm's kinematics at the measured q.
            qdot: measured joint velocities, rad/s.
            t: time since the segment's modes were confirmed, s.
            now: the cycle's time, s.
            hold: the joint positions captured at the segment's first cycle, rad (None: not
                yet captured).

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
    ) -> PullCommand:
        """The joint torques of the force law and the wrench they command."""
        c = self.config
        assert self._controller is not None
        speed = pull_speed(sample, qdot)
        if self._regulator is not None:
            last = self._last_cycle
            dt = 0.0 if last is None else now - last
            force = self._regulator.update(speed, dt)
        else:
            ramp = min(1.0, t / c.force_ramp_time) if c.force_ramp_time > 0 else 1.0
            force = self.goal.pull_force * ramp
        self._last_cycle = now
        self._check_ceiling(force, speed, now)
        wrench = door_pull_wrench(force)
        terms = self._controller.compute(sample.q, qdot, wrench, sample)
        return PullCommand(task_torque=terms.tau - terms.gravity, wrench=wrench * terms.task_scale)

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
    cls.name: cls for cls in (ForcePull, MultimodePull, PositionPull)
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
