"""The door-opening task of thesis 5.3.1 as a state machine with one call per control cycle.

Stages (thesis 5.3.1, numbered 1..5 as there):

1. ``APPROACH``: every joint in POSITION; IK (damped least squares) to a pre-grasp pose, set
   back along the gripper axis, then to the grasp pose, interpolated within velocity limits.
2. ``GRASP``: close the gripper on the knob (a service of the sim standing in for it).
3. ``PULL``: pull with the chosen strategy (:class:`Strategy`; each one a class of
   :mod:`mrr_supervisor.door_strategies`) until the door angle reaches the target, or the
   repositioning angle.
4. ``REPOSITION``: every joint PASSIVE with gravity feed-forward; the cart moves (and turns)
   so that the tool is again where it was, relative to the cart, at the grasp: the arm is
   back in its grasp posture, having followed the knob passively; then pull again. The move
   is computed from the arm's own forward kinematics, not from the door.
5. ``RELEASE``: every joint back in POSITION (holding where it is), open the gripper.

``DONE`` and ``ABORTED`` are terminal. Transitions are the explicit table
:data:`TRANSITIONS`; any other is rejected with :class:`IllegalTransition`.

Door angle without the door's geometry. The gripper holds the knob rigidly (thesis 5.2:
"the gripper holds the door handle or knob firmly"), so the tool frame is fixed to the door
leaf, and the leaf turns about a vertical hinge. Whatever the hinge's position and the radius
r, the tool's pose then changes by a rotation about a vertical line: g(t) = Rot_hinge(theta)
g(0), so its orientation changes by R(t) = Rz(theta) R(0): r and the pivot appear only in the
translation. The angle is therefore the rotation of R(t) R(0)^T about the vertical,
theta = atan2(M10 - M01, M00 + M11) (exact for a pure Rz and the least-squares twist angle
otherwise), which needs the tool pose only. The tool's y axis (the gripper axis) stays along
the door normal, so the force strategy's pull along -y is always perpendicular to the leaf,
the direction that opens it with the least force (5.3.2). The measurement needs the cart
still, or the cart's own motion: after REPOSITION the reference orientation is turned by the
cart's yaw (the base's odometry, :meth:`DoorAngleEstimator.rebase`), so a door that moved while
the cart did is still counted (in the sim it turned about 10 deg per repositioning, and without
this the estimate fell that far behind the truth each time and the pull overshot the target).
The direction in which the door turns (the hinge side) is latched from the first degree of motion.
A closed door cannot turn further closed, so a latched sense under which the first pull reads
more than ``relatch_threshold`` below zero was a transient's (the grasp or a mode switch jolting
the wrist the other way first; seen in a 250 Hz demo run, whose estimate then read -19.6 deg with
the door at +19.7 deg): the sense flips. Until the first repositioning the estimate is
thus the rotation since the grasp whichever way it went, less a 2 deg hysteresis.

The node feeds :meth:`DoorTask.step` with the latest module states every cycle and gets back
the commands for every joint, the service requests to issue (each exactly once), feedback and,
at the end, the result. Service replies come back through the ``on_*`` methods. Nothing here
blocks or talks to ROS.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING

import numpy as np
from mrr_protocol.codec import FaultCode, Mode
from numpy.typing import ArrayLike

from mrr_supervisor.exceptions import ConfigError, IllegalTransition, PullAborted
from mrr_supervisor.force_control import DEFAULT_DAMPING_TIME_CONSTANT, estimate_tool_wrench
from mrr_supervisor.ik import JointTrajectory, offset_along_tool, plan_joint_path, solve_ik
from mrr_supervisor.model import ArmModel, FloatArray, KinematicsSample

if TYPE_CHECKING:
    from mrr_supervisor.door_strategies import PullStrategy


class Stage(Enum):
    """Stages of the door task (thesis 5.3.1) and the two terminal states."""

    APPROACH = "approach"
    GRASP = "grasp"
    PULL = "pull"
    REPOSITION = "reposition"
    RELEASE = "release"
    DONE = "done"
    ABORTED = "aborted"


#: Allowed stage transitions; everything else is illegal.
TRANSITIONS: dict[Stage, frozenset[Stage]] = {
    Stage.APPROACH: frozenset({Stage.GRASP, Stage.ABORTED}),
    Stage.GRASP: frozenset({Stage.PULL, Stage.ABORTED}),
    Stage.PULL: frozenset({Stage.REPOSITION, Stage.RELEASE, Stage.ABORTED}),
    Stage.REPOSITION: frozenset({Stage.PULL, Stage.ABORTED}),
    Stage.RELEASE: frozenset({Stage.DONE, Stage.ABORTED}),
    Stage.DONE: frozenset(),
    Stage.ABORTED: frozenset(),
}


def check_transition(source: Stage, target: Stage) -> None:
    """Raise :class:`IllegalTransition` unless ``source -> target`` is in :data:`TRANSITIONS`."""
    allowed = TRANSITIONS[source]
    if target not in allowed:
        raise IllegalTransition(source.value, target.value, sorted(s.value for s in allowed))


class Strategy(Enum):
    """How the door is pulled (``OpenDoor.strategy``)."""

    FORCE = "force"  # every joint TORQUE: tau = J_b^T F_b + g - D q_dot
    MULTIMODE = "multimode"  # thesis 6.4: one joint POSITION, the rest PASSIVE
    POSITION = "position"  # baseline: every joint POSITION along an arc from a radius estimate
    ADAPTIVE = "adaptive"  # baseline: every joint TORQUE along a tangent estimated from motion


#: Thesis 6.4: "only one joint is in active mode, the elbow and wrist joints are in passive
#: mode", and 7: "only one MRR joint is actively controlled, another MRR joint and the
#: spherical wrist are in passive mode". Of the thesis arm's MRR joints (waist, shoulder,
#: elbow) the elbow is named passive, and the one that changes the reach toward the door is
#: the shoulder; the waist follows the knob's sideways motion passively.
MULTIMODE_DEFAULT_ACTIVE_JOINT = "shoulder"

#: Fault codes (``mrr_protocol.codec.FaultCode``), as words for messages.
FAULT_NAMES: dict[int, str] = {
    int(code): code.name.lower().replace("_", " ")
    for code in FaultCode
    if code is not FaultCode.NONE
}


def stage_modes(
    strategy: Strategy,
    stage: Stage,
    joint_names: Sequence[str],
    active_joint: str,
    *,
    compliant_grasp: bool = False,
) -> dict[str, Mode]:
    """The working mode each joint must be in during ``stage``.

    Args:
        strategy: the pull strategy.
        stage: the task stage.
        joint_names: the arm's joints.
        active_joint: the ACTIVE joint of the multimode strategy.
        compliant_grasp: the grasp in TORQUE (gravity and a joint impedance about the grasp
            pose, ``DoorTaskConfig.grasp_stiffness``) instead of POSITION.

    Returns:
        joint name -> mode.
    """
    if stage is Stage.REPOSITION:
        return dict.fromkeys(joint_names, Mode.PASSIVE)
    if stage is Stage.GRASP and compliant_grasp:
        return dict.fromkeys(joint_names, Mode.TORQUE)
    if stage is Stage.PULL:
        return _strategy_class(strategy).pull_modes(joint_names, active_joint)
    return dict.fromkeys(joint_names, Mode.POSITION)


def _strategy_class(strategy: Strategy) -> type[PullStrategy]:
    """The class of :mod:`mrr_supervisor.door_strategies` registered for ``strategy``."""
    # imported here: the strategies module builds on this one's types (DoorGoal, the config)
    from mrr_supervisor.door_strategies import strategy_class

    return strategy_class(strategy.value)


def vertical_rotation_angle(R_rel: ArrayLike) -> float:
    """Angle of a rotation about the vertical (z) axis, rad: atan2(M10 - M01, M00 + M11).

    Exact when ``R_rel`` is a pure rotation about z; otherwise the twist angle of its
    swing-twist decomposition about z.
    """
    M = np.asarray(R_rel, dtype=float)
    return math.atan2(M[1, 0] - M[0, 1], M[0, 0] + M[1, 1])


class DoorAngleEstimator:
    """Door angle from the tool orientation alone (see the module docstring).

    Args:
        opening_sign: +1 if the door opens by a positive rotation about the base's +z, -1 if
            negative, None to latch it from the first ``latch_threshold`` of motion.
        latch_threshold: rotation that fixes the opening sign, rad.
        relatch_threshold: a latched sign under which the estimate falls this far below zero
            before the first :meth:`rebase` flips (a closed door only opens), rad.
    """

    def __init__(
        self,
        opening_sign: int | None = None,
        latch_threshold: float = math.radians(1.0),
        relatch_threshold: float = math.radians(2.0),
    ):
        if opening_sign not in (None, 1, -1):
            raise ConfigError(f"opening_sign must be +1, -1 or None, got {opening_sign}")
        self.opening_sign = opening_sign
        self._latched = opening_sign is None  # the sign is ours to latch, and to correct
        self.latch_threshold = latch_threshold
        self.relatch_threshold = relatch_threshold
        self._rebased = False
        self._R_ref: FloatArray | None = None
        self._offset = 0.0
        self._raw = 0.0
        self.angle = 0.0

    def reference(self, R_tool: ArrayLike, angle: float | None = None) -> None:
        """Take ``R_tool`` as the orientation at door angle ``angle`` (default: the current)."""
        self._R_ref = np.array(R_tool, dtype=float)
        self._offset = self.angle if angle is None else float(angle)
        self.angle = self._offset
        self._raw = 0.0

    def rebase(self, base_yaw: float) -> None:
        """Re-express the reference after the base (cart) turned by ``base_yaw`` rad.

        R_ref <- Rz(base_yaw)^T R_ref, the reference in the new base frame (the sense of
        opening is then settled: it no longer flips). A world-fixed
        orientation R_w reads B^T R_w from base B; after the base turns by Rz(psi) it reads
        Rz(psi)^T B^T R_w. The next :meth:`update` then measures the door's rotation since the
        reference, including any during the cart's move.
        """
        if self._R_ref is None:
            raise ConfigError("the door angle estimator has no reference orientation yet")
        c, s = math.cos(base_yaw), math.sin(base_yaw)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self._R_ref = Rz.T @ self._R_ref
        self._rebased = True

    def update(self, R_tool: ArrayLike) -> float:
        """New estimate from the current tool orientation in ``mrr_base``, rad (>= 0 opens)."""
        if self._R_ref is None:
            raise ConfigError("the door angle estimator has no reference orientation yet")
        raw = vertical_rotation_angle(np.asarray(R_tool) @ self._R_ref.T)
        self._raw = raw
        if self.opening_sign is None:
            if abs(raw) >= self.latch_threshold:
                self.opening_sign = 1 if raw > 0 else -1
            else:
                self.angle = self._offset + abs(raw)
                return self.angle
        angle = self._offset + self.opening_sign * raw
        if self._latched and not self._rebased and angle < -self.relatch_threshold:
            # A closed door cannot close further. Before a repositioning, the offset is the
            # rotation since the grasp read with the same wrong sign: flip it too.
            self.opening_sign = -self.opening_sign
            self._offset = -self._offset
            angle = self._offset + self.opening_sign * raw
        self.angle = angle
        return self.angle


# ------------------------------------------------------------------------------ data types
@dataclass(frozen=True)
class JointReading:
    """Latest state of one module (from ``mrr_msgs/ModuleState``).

    Attributes:
        position: rad.
        velocity: rad/s.
        torque: measured output torque, N·m.
        mode: working mode in effect.
        stamp: time of the state in the task's clock, s.
        fault_code: ModuleState FAULT_*; 0 is healthy.
        fault_message: the module's explanation.
        module_lost: the driver lost the module (STATUS_MODULE_LOST).
    """

    position: float
    velocity: float
    torque: float
    mode: Mode
    stamp: float
    fault_code: int = 0
    fault_message: str = ""
    module_lost: bool = False


@dataclass(frozen=True)
class DoorGoal:
    """An ``OpenDoor`` goal in SI units.

    Attributes:
        knob_pose: 4x4 grasp pose of ``tool`` at the knob, in ``mrr_base``: the gripper axis
            (+y) pointing into the door along its normal, z up (stands in for perception).
        pull_force: N (> 0).
        target_angle: door angle to reach, rad (> 0).
        strategy: pull strategy.
        active_joint: multimode ACTIVE joint; "" means :data:`MULTIMODE_DEFAULT_ACTIVE_JOINT`.
        radius_estimate: position baseline only: the door radius it assumes, m (> 0).
    """

    knob_pose: FloatArray
    pull_force: float = 30.0
    target_angle: float = math.radians(30.0)
    strategy: Strategy = Strategy.FORCE
    active_joint: str = ""
    radius_estimate: float = 0.0


@dataclass(frozen=True)
class DoorTaskConfig:
    """Settings of the task (the node's parameters). Units SI; angles rad.

    Attributes:
        pre_grasp_standoff: pre-grasp distance back from the knob along the gripper axis, m.
        approach_speed_fraction: fraction of the joint velocity limits used in the approach.
        grasp_tolerance: largest tool-to-knob distance at which the grasp is requested, m.
        settle_timeout: time allowed after the approach trajectory to come within
            ``grasp_tolerance``, s.
        force_ramp_time: time over which the pull force rises from 0, s (constant pull).
        pull_speed: force strategy: 0 pulls with the goal's force (5.1), ramped in over
            ``force_ramp_time``; > 0 pulls with the least force up to the goal's that keeps the
            knob moving at this speed along the pull, m/s
            (:class:`~mrr_supervisor.force_control.PullForceRegulator`).
        pull_speed_ki: integral gain of that regulator, N/(m/s)/s.
        pull_speed_kp: proportional gain of that regulator, N/(m/s).
        damping: joint damping for the force law, N·m·s/rad per joint name; missing joints
            get M_ii(q_grasp) / ``damping_time_constant``.
        damping_time_constant: see :func:`mrr_supervisor.force_control.default_damping`, s.
        torque_limit_fraction: fraction of each module's rated torque the force law may use.
        reposition_angle: door angle between repositionings (thesis 5.3.1: 15..20 deg).
        limit_margin: a joint this close to a position limit, and closer to it than when the
            pull began, triggers an early repositioning (the DAUJ's +-30 deg yaw is what limits
            a pull from one cart placement).
        reposition_min_remaining: no repositioning when the target is this close.
        multimode_joint_speed: speed of the ACTIVE joint in the multimode pull, rad/s.
        position_door_rate: door rate the position baseline commands along its arc, rad/s.
        hinge_side: position baseline: +1 if the hinge is on the tool's +x side at the grasp,
            -1 on its -x side (the thesis's door, Fig. 5-4 / App. B, is -1).
        opening_sign: door opening sense about +z of ``mrr_base`` for the angle estimate;
            None latches it from the motion (needs no door knowledge).
        cart_speed: cart speed requested for repositioning, m/s.
        stale_timeout: a module state older than this aborts the task, s.
        mode_switch_timeout: time allowed for a mode change to show in the state, s.
        service_timeout: time allowed for a grasp or release reply, s.
        cart_timeout: time allowed for a cart move, s.
        stall_timeout: pulling this long without ``stall_angle`` of progress aborts, s.
        adaptive_gain: adaptive strategy: gain gamma of its tangent estimate's update law,
            s/m^2 (the estimate turns toward the tool's horizontal velocity v at a rate gamma
            |v|^2: 4000 is a 0.1 s time constant at 5 cm/s, so the estimate lags a door
            turning at omega by about omega / (gamma |v|^2) rad).
        adaptive_radial_gain: adaptive strategy: integral gain of its radial force loop, which
            drives the measured radial force at the knob to zero, 1/s.
        ceiling_time: the force (and the adaptive) strategy pulling with the goal's whole
            ``pull_force`` this long while the knob moves slower than ``CEILING_SPEED`` aborts,
            naming the ceiling: the door needs more than the goal allows (its friction and
            closer over the radius, (5.2)), s (0: off; then only ``stall_timeout`` ends such a
            pull).
        stall_angle: progress that resets the stall timer, rad.
        max_duration: the whole task may take this long, s.
        grasp_stiffness: the compliant grasp (issue 23): in the grasp stage every joint is in
            TORQUE with gravity plus K (q_grasp - q) - D qdot, this K, N·m/rad, so the closing
            gripper closes no loop against an arm held stiff by its position loops and its
            drives' friction (64.8 N at the knob in ``grasp_switch_study.py``, 2.4 N with K =
            150); 0: the grasp in POSITION, as before.
        grasp_damping: that impedance's D, N·m·s/rad.
        grasp_settle_time: time in the compliant modes before the gripper closes, s (the
            switch from the approach's POSITION settles).
    """

    pre_grasp_standoff: float = 0.10
    approach_speed_fraction: float = 0.3
    grasp_tolerance: float = 0.01
    settle_timeout: float = 3.0
    force_ramp_time: float = 0.5
    pull_speed: float = 0.0
    pull_speed_ki: float = 300.0
    pull_speed_kp: float = 160.0
    damping: Mapping[str, float] = field(default_factory=dict)
    damping_time_constant: float = DEFAULT_DAMPING_TIME_CONSTANT
    torque_limit_fraction: float = 1.0
    reposition_angle: float = math.radians(15.0)
    limit_margin: float = math.radians(2.0)
    reposition_min_remaining: float = math.radians(5.0)
    multimode_joint_speed: float = 0.05
    position_door_rate: float = math.radians(3.0)
    hinge_side: int = -1
    opening_sign: int | None = None
    cart_speed: float = 0.1
    stale_timeout: float = 0.1
    mode_switch_timeout: float = 1.0
    service_timeout: float = 5.0
    cart_timeout: float = 30.0
    stall_timeout: float = 15.0
    adaptive_gain: float = 4000.0
    adaptive_radial_gain: float = 5.0
    ceiling_time: float = 2.0
    stall_angle: float = math.radians(0.5)
    max_duration: float = 240.0
    grasp_stiffness: float = 150.0
    grasp_damping: float = 10.0
    grasp_settle_time: float = 0.2


@dataclass(frozen=True)
class JointCommand:
    """One module's command, as ``mrr_msgs/ModuleCommand``.

    Attributes:
        mode: the mode the command is meant for (the module's current mode).
        setpoint: rad in POSITION, N·m in TORQUE, ignored in PASSIVE.
        feedforward: N·m added in TORQUE and PASSIVE (gravity g_i(q)).
    """

    mode: Mode
    setpoint: float
    feedforward: float = 0.0


@dataclass(frozen=True)
class ModeRequest:
    """Ask the joint's driver (``set_mode``) to switch ``joint`` to ``mode``."""

    joint: str
    mode: Mode


@dataclass(frozen=True)
class GraspRequest:
    """Close the gripper on the knob (the sim's ``/sim/grasp``)."""


@dataclass(frozen=True)
class ReleaseRequest:
    """Open the gripper (the sim's ``/sim/release``)."""


@dataclass(frozen=True)
class CartMoveRequest:
    """Move the cart by (dx, dy) m and turn it by dyaw rad about its vertical waist axis.

    The displacement is expressed in the current ``mrr_base`` frame: the new ``mrr_base`` pose
    in the old one is a translation (dx, dy, 0) followed by a rotation Rz(dyaw). ``speed`` is
    the requested travel speed, m/s.
    """

    dx: float
    dy: float
    dyaw: float
    speed: float


Request = ModeRequest | GraspRequest | ReleaseRequest | CartMoveRequest


@dataclass(frozen=True)
class TaskFeedback:
    """``OpenDoor`` feedback.

    Attributes:
        stage: current stage.
        door_angle: estimate from the tool pose, rad.
        wrench_command: wrench the force law commands at ``tool`` (zero otherwise), in tool.
        wrench_estimate: wrench at ``tool`` estimated from the modules' torque sensors.
        joint_names: arm joints.
        joint_modes: their modes as reported by the modules.
    """

    stage: Stage
    door_angle: float
    wrench_command: FloatArray
    wrench_estimate: FloatArray
    joint_names: tuple[str, ...]
    joint_modes: tuple[Mode, ...]


@dataclass(frozen=True)
class TaskResult:
    """``OpenDoor`` result."""

    success: bool
    angle_reached: float
    duration: float
    message: str
    failed_module: str = ""


@dataclass(frozen=True)
class TaskOutput:
    """Everything one :meth:`DoorTask.step` produces."""

    commands: dict[str, JointCommand]
    requests: tuple[Request, ...]
    feedback: TaskFeedback
    result: TaskResult | None


def cart_move_to_restore(
    tool_at_grasp: ArrayLike, tool_now: ArrayLike
) -> tuple[float, float, float]:
    """Planar cart move (dx, dy, dyaw) after which the tool is where it was at the grasp.

    With the tool held by the knob, moving ``mrr_base`` by P (a planar transform in the current
    base frame) changes the tool pose seen from the base to P^-1 g_now. Choosing the planar part
    of P = g_now g_grasp^-1 makes that g_grasp again: the arm is back in its grasp posture.

    Args:
        tool_at_grasp: 4x4 tool pose in ``mrr_base`` at the grasp.
        tool_now: 4x4 tool pose in ``mrr_base`` now.

    Returns:
        (dx, dy) in m and dyaw in rad, in the current ``mrr_base`` frame.
    """
    g0 = np.asarray(tool_at_grasp, dtype=float)
    g1 = np.asarray(tool_now, dtype=float)
    yaw = vertical_rotation_angle(g1[:3, :3] @ g0[:3, :3].T)
    c, s = math.cos(yaw), math.sin(yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    translation = g1[:3, 3] - Rz @ g0[:3, 3]
    return float(translation[0]), float(translation[1]), yaw


def _latest_mode_requests(requests: Sequence[Request]) -> tuple[Request, ...]:
    """Requests in order, keeping only the last mode request per joint."""
    last = {r.joint: k for k, r in enumerate(requests) if isinstance(r, ModeRequest)}
    return tuple(
        r for k, r in enumerate(requests) if not isinstance(r, ModeRequest) or last[r.joint] == k
    )


# ------------------------------------------------------------------------------------ task
class DoorTask:
    """One door-opening run.

    Args:
        model: the arm.
        goal: the goal.
        config: settings.

    Raises:
        ConfigError: a goal field or setting is out of range.
    """

    def __init__(self, model: ArmModel, goal: DoorGoal, config: DoorTaskConfig | None = None):
        self.model = model
        self.goal = goal
        self.config = config or DoorTaskConfig()
        self._validate()
        self.active_joint = goal.active_joint or MULTIMODE_DEFAULT_ACTIVE_JOINT
        self._strategy = _strategy_class(goal.strategy)(model, goal, self.config)
        self.stage = Stage.APPROACH
        self.estimator = DoorAngleEstimator(self.config.opening_sign)
        self._names = model.joint_names
        self._start: float | None = None
        self._stage_start = 0.0
        self._now = 0.0
        self._requests: list[Request] = []
        self._pending_modes: dict[str, tuple[Mode, float]] = {}
        self._pending_service: tuple[str, float] | None = None
        self._cart_move: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the requested move
        self._service_reply: tuple[str, bool, str] | None = None
        self._cart_turned: float | None = None  # the odometry's turn of the last cart move
        self._result: TaskResult | None = None
        self._hold: FloatArray | None = None
        self._position_target: FloatArray | None = None
        self._task_torque = np.zeros(model.dof)
        self._wrench_command = np.zeros(6)
        self._wrench_estimate = np.zeros(6)
        self._modes_confirmed_at: float | None = None
        self._trajectory: JointTrajectory | None = None
        self._grasp_q: FloatArray | None = None
        self._grasp_tool: FloatArray | None = None
        self._last_reposition_angle = 0.0
        #: each joint's room to its nearer limit when the pull (segment) began, rad
        self._pull_limit_room = np.full(model.dof, np.inf)
        self._next_reposition = self.config.reposition_angle
        self._progress = (0.0, 0.0)
        self._first_missing: dict[str, float] = {}

    # -------------------------------------------------------------------------- validation
    def _validate(self) -> None:
        g, c = self.goal, self.config
        pose = np.asarray(g.knob_pose, dtype=float)
        if pose.shape != (4, 4) or not np.allclose(
            pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-6
        ):
            raise ConfigError("knob_pose must be a 4x4 rigid transformation in mrr_base")
        if not (math.isfinite(g.pull_force) and g.pull_force > 0.0):
            raise ConfigError(f"pull_force must be > 0 N, got {g.pull_force}")
        if not 0.0 < g.target_angle < math.pi / 2:
            raise ConfigError(
                f"target_angle must be in (0, 90) deg, got {math.degrees(g.target_angle):.1f} deg"
            )
        _strategy_class(g.strategy).check_goal(g)
        if c.hinge_side not in (1, -1):
            raise ConfigError(f"hinge_side must be +1 or -1, got {c.hinge_side}")
        if not 0.0 < c.torque_limit_fraction <= 1.0:
            raise ConfigError("torque_limit_fraction must be in (0, 1]")
        if not (math.isfinite(c.pull_speed) and c.pull_speed >= 0.0):
            raise ConfigError(f"pull_speed must be >= 0 m/s, got {c.pull_speed}")
        if c.reposition_angle <= 0.0 or c.stale_timeout <= 0.0:
            raise ConfigError("reposition_angle and stale_timeout must be > 0")
        if not (c.adaptive_gain > 0.0 and c.adaptive_radial_gain >= 0.0):
            raise ConfigError(
                "adaptive_gain must be > 0 s/m^2 and adaptive_radial_gain >= 0 1/s, got "
                f"{c.adaptive_gain} and {c.adaptive_radial_gain}"
            )

    # ------------------------------------------------------------------------ public events
    @property
    def result(self) -> TaskResult | None:
        """The result once the task is DONE or ABORTED, else None."""
        return self._result

    @property
    def door_angle(self) -> float:
        """Current door angle estimate, rad."""
        return self.estimator.angle

    def on_mode_result(self, joint: str, success: bool, message: str) -> None:
        """Reply of a ``set_mode`` call issued for a :class:`ModeRequest`."""
        if not success and self.stage is not Stage.ABORTED:
            self.abort(f"module '{joint}' refused the mode change: {message}", joint)

    def on_grasp_result(self, success: bool, message: str) -> None:
        """Reply of the grasp service."""
        self._service_reply = ("grasp", success, message)

    def on_release_result(self, success: bool, message: str) -> None:
        """Reply of the release service."""
        self._service_reply = ("release", success, message)

    def on_cart_move_result(self, success: bool, message: str, turned: float | None = None) -> None:
        """Report that the cart move finished (or failed).

        ``turned``: the turn the base's odometry measured over the move, rad; None when there
        is no odometry, and the commanded turn is counted instead.
        """
        self._service_reply = ("cart", success, message)
        self._cart_turned = turned

    def cancel(self, reason: str = "cancelled by the client") -> None:
        """Stop the task: stop pulling and hold (the node calls this on a cancel request)."""
        self.abort(reason)

    def abort(self, reason: str, failed_module: str = "") -> None:
        """Go to ABORTED: every joint to POSITION holding where it is; the result says why."""
        if self.stage in (Stage.DONE, Stage.ABORTED):
            return
        self._goto(Stage.ABORTED)
        self._result = TaskResult(
            False, self.estimator.angle, self._elapsed(), reason, failed_module
        )

    # ---------------------------------------------------------------------------- the cycle
    def step(self, now: float, readings: Mapping[str, JointReading]) -> TaskOutput:
        """One control cycle.

        Args:
            now: current time in the clock of the readings' stamps, s.
            readings: latest state per joint name.

        Returns:
            Commands for every joint, new requests, feedback and (at the end) the result.
        """
        if self._start is None:
            self._start = now
            self._stage_start = now
        self._now = now
        if self.stage not in (Stage.DONE, Stage.ABORTED):
            self._check_health(now, readings)
        q, qdot, tau, modes = self._unpack(readings)
        sample = self.model.evaluate(q)
        self._wrench_estimate = estimate_tool_wrench(sample, tau)
        if self._hold is None:
            self._hold = q.copy()
        if (
            self.stage not in (Stage.DONE, Stage.ABORTED)
            and self._elapsed() > self.config.max_duration
        ):
            self.abort(
                f"the task did not finish within {self.config.max_duration:.0f} s "
                f"(stage {self.stage.value}, door at {math.degrees(self.door_angle):.1f} deg)"
            )
        self._wrench_command = np.zeros(6)
        self._task_torque = np.zeros(self.model.dof)
        desired = stage_modes(
            self.goal.strategy,
            self.stage,
            self._names,
            self.active_joint,
            compliant_grasp=self.config.grasp_stiffness > 0.0,
        )
        confirmed = self._manage_modes(desired, modes)
        handler = {
            Stage.APPROACH: self._approach,
            Stage.GRASP: self._grasp,
            Stage.PULL: self._pull,
            Stage.REPOSITION: self._reposition,
            Stage.RELEASE: self._release,
        }.get(self.stage)
        if handler is not None:
            handler(sample, qdot, confirmed)
        if self.stage is Stage.ABORTED:
            self._wrench_command = np.zeros(6)
            self._task_torque = np.zeros(self.model.dof)
            self._manage_modes(
                stage_modes(self.goal.strategy, Stage.ABORTED, self._names, ""), modes
            )
        commands = self._commands(sample, modes)
        requests = _latest_mode_requests(self._requests)
        self._requests.clear()
        feedback = TaskFeedback(
            stage=self.stage,
            door_angle=self.estimator.angle,
            wrench_command=self._wrench_command.copy(),
            wrench_estimate=self._wrench_estimate.copy(),
            joint_names=self._names,
            joint_modes=tuple(modes),
        )
        return TaskOutput(commands, requests, feedback, self._result)

    # ------------------------------------------------------------------------------ helpers
    def _elapsed(self) -> float:
        return 0.0 if self._start is None else self._now - self._start

    def _goto(self, stage: Stage) -> None:
        check_transition(self.stage, stage)
        self.stage = stage
        self._stage_start = self._now
        self._modes_confirmed_at = None
        self._hold = None  # captured from the measured q on the next cycle
        self._position_target = None
        self._pending_service = None
        self._service_reply = None

    def _check_health(self, now: float, readings: Mapping[str, JointReading]) -> None:
        for name in self._names:
            r = readings.get(name)
            if r is None:
                first = self._first_missing.setdefault(name, now)
                if now - first > self.config.stale_timeout:
                    self.abort(f"no state from module '{name}' since the task started", name)
                    return
                continue
            if r.fault_code or r.mode is Mode.FAULT or r.module_lost:
                what = FAULT_NAMES.get(r.fault_code, f"code {r.fault_code}")
                detail = f": {r.fault_message}" if r.fault_message else ""
                lost = " (module lost)" if r.module_lost else ""
                self.abort(f"module '{name}' reported a fault, {what}{lost}{detail}", name)
                return
            age = now - r.stamp
            if age > self.config.stale_timeout:
                self.abort(
                    f"state of module '{name}' is stale: {age * 1e3:.0f} ms old "
                    f"(limit {self.config.stale_timeout * 1e3:.0f} ms)",
                    name,
                )
                return

    def _unpack(
        self, readings: Mapping[str, JointReading]
    ) -> tuple[FloatArray, FloatArray, FloatArray, list[Mode]]:
        n = self.model.dof
        q = np.zeros(n) if self._hold is None else self._hold.copy()
        qdot = np.zeros(n)
        tau = np.zeros(n)
        modes = [Mode.OFF] * n
        for i, name in enumerate(self._names):
            r = readings.get(name)
            if r is None:
                continue
            q[i], qdot[i], tau[i] = r.position, r.velocity, r.torque
            modes[i] = Mode(r.mode)
        return q, qdot, tau, modes

    def _manage_modes(self, desired: Mapping[str, Mode], modes: Sequence[Mode]) -> bool:
        """Request missing mode changes once each; True when every joint is in its mode."""
        all_ok = True
        for name, mode in zip(self._names, modes, strict=True):
            want = desired[name]
            if mode is want:
                self._pending_modes.pop(name, None)
                continue
            all_ok = False
            pending = self._pending_modes.get(name)
            if pending is None or pending[0] is not want:
                self._pending_modes[name] = (want, self._now)
                self._requests.append(ModeRequest(name, want))
            elif (
                self._now - pending[1] > self.config.mode_switch_timeout
                and self.stage is not Stage.ABORTED
            ):
                self.abort(
                    f"module '{name}' did not switch to {want.name} within "
                    f"{self.config.mode_switch_timeout:.1f} s (still {mode.name})",
                    name,
                )
        if all_ok and self._modes_confirmed_at is None:
            self._modes_confirmed_at = self._now
        return all_ok

    def _service(self, kind: str, request: Request, timeout: float) -> tuple[bool, str] | None:
        """Issue ``request`` once; return (success, message) when its reply is in."""
        if self._pending_service is None:
            self._pending_service = (kind, self._now)
            self._service_reply = None
            self._requests.append(request)
            return None
        if self._service_reply is not None and self._service_reply[0] == kind:
            _, ok, message = self._service_reply
            self._service_reply = None
            return ok, message
        if self._now - self._pending_service[1] > timeout:
            return False, f"no reply to the {kind} request within {timeout:.1f} s"
        return None

    def _commands(self, sample: KinematicsSample, modes: Sequence[Mode]) -> dict[str, JointCommand]:
        hold = self._hold if self._hold is not None else sample.q
        target = self._position_target if self._position_target is not None else hold
        out: dict[str, JointCommand] = {}
        for i, (name, mode) in enumerate(zip(self._names, modes, strict=True)):
            g = float(sample.gravity[i])
            if mode is Mode.TORQUE:
                out[name] = JointCommand(mode, float(self._task_torque[i]), g)
            elif mode is Mode.PASSIVE:
                out[name] = JointCommand(mode, 0.0, g)
            elif mode is Mode.POSITION:
                out[name] = JointCommand(mode, float(target[i]), 0.0)
            else:
                out[name] = JointCommand(Mode.POSITION, float(sample.q[i]), 0.0)
        return out

    # ------------------------------------------------------------------------------- stages
    def _approach(self, sample: KinematicsSample, qdot: FloatArray, confirmed: bool) -> None:
        c = self.config
        if self._trajectory is None:
            grasp = np.asarray(self.goal.knob_pose, dtype=float)
            pre = offset_along_tool(grasp, -c.pre_grasp_standoff)
            r_pre = solve_ik(self.model, pre, sample.q)
            r_grasp = solve_ik(self.model, grasp, r_pre.q) if r_pre.success else r_pre
            if not (r_pre.success and r_grasp.success):
                which = "pre-grasp" if not r_pre.success else "grasp"
                self.abort(f"approach: the {which} pose is out of reach: {r_grasp.message}")
                return
            self._trajectory = plan_joint_path(
                [sample.q, r_pre.q, r_grasp.q],
                self.model.velocity_limits,
                speed_fraction=c.approach_speed_fraction,
            )
        if not confirmed or self._modes_confirmed_at is None:
            return  # hold until every joint is in POSITION
        t = self._now - self._modes_confirmed_at
        self._position_target, _ = self._trajectory.sample(t)
        if t < self._trajectory.duration:
            return
        distance = float(np.linalg.norm(sample.tool_pose[:3, 3] - self.goal.knob_pose[:3, 3]))
        if distance <= c.grasp_tolerance:
            self._goto(Stage.GRASP)
            self._position_target = self._trajectory.final
        elif t > self._trajectory.duration + c.settle_timeout:
            self.abort(
                f"approach: the tool stopped {distance * 1e3:.1f} mm from the knob "
                f"(tolerance {c.grasp_tolerance * 1e3:.1f} mm)"
            )

    def _grasp(self, sample: KinematicsSample, qdot: FloatArray, confirmed: bool) -> None:
        c = self.config
        if self._trajectory is not None:
            self._position_target = self._trajectory.final
        if c.grasp_stiffness > 0.0:
            # Compliant: gravity (the command's feed-forward) plus a joint impedance about the
            # grasp pose. The gripper closes once the joints are in TORQUE and settled.
            if not confirmed or self._modes_confirmed_at is None:
                return
            target = self._position_target if self._position_target is not None else sample.q
            self._task_torque = c.grasp_stiffness * (target - sample.q) - c.grasp_damping * qdot
            if self._pending_service is None and (
                self._now - self._modes_confirmed_at < c.grasp_settle_time
            ):
                return
        reply = self._service("grasp", GraspRequest(), self.config.service_timeout)
        if reply is None:
            return
        ok, message = reply
        if not ok:
            self.abort(f"grasp failed: {message}")
            return
        self._grasp_q = sample.q.copy()
        self._grasp_tool = sample.tool_pose.copy()
        self.estimator.reference(sample.tool_pose[:3, :3], 0.0)
        self._goto(Stage.PULL)

    def _limit_room(self, q: FloatArray) -> FloatArray:
        """Per joint, how far ``q`` is from the nearer position limit, rad (inf: continuous)."""
        return np.minimum(q - self.model.lower_limits, self.model.upper_limits - q)

    def _enter_pull(self, sample: KinematicsSample) -> None:
        """Set up the pull once the modes are in (called at the first confirmed cycle)."""
        # Measure against the old reference before taking the new one: the angle of the last
        # update is stale by whatever the tool turned since (e.g. the end of a cart turn that
        # comes after the move's reply, or the door moving during the mode switch). Kept, it is
        # an offset the rest of the task carries, and the pull ends that far off the target.
        self.estimator.update(sample.tool_pose[:3, :3])
        self.estimator.reference(sample.tool_pose[:3, :3])
        self._pull_limit_room = self._limit_room(sample.q)
        self._progress = (self.estimator.angle, self._now)
        assert self._grasp_q is not None
        try:
            self._strategy.begin(sample, self.estimator.angle, self._grasp_q)
        except PullAborted as exc:
            self.abort(exc.reason, exc.failed_module)

    def _pull(self, sample: KinematicsSample, qdot: FloatArray, confirmed: bool) -> None:
        c, goal = self.config, self.goal
        if not confirmed or self._modes_confirmed_at is None:
            return  # joints hold (POSITION) or carry gravity only (TORQUE/PASSIVE) meanwhile
        if self._modes_confirmed_at == self._now:
            self._enter_pull(sample)
            if self.stage is not Stage.PULL:
                return
        angle = self.estimator.update(sample.tool_pose[:3, :3])
        t = self._now - self._modes_confirmed_at
        try:
            command = self._strategy.command(
                sample, qdot, t, self._now, self._hold, wrench_estimate=self._wrench_estimate
            )
        except PullAborted as exc:
            self.abort(exc.reason, exc.failed_module)
            return
        if command.task_torque is not None:
            self._task_torque = command.task_torque
        if command.wrench is not None:
            self._wrench_command = command.wrench
        if command.position_target is not None:
            self._position_target = command.position_target
        # Progress, reposition and end of the pull.
        if angle >= self._progress[0] + c.stall_angle:
            self._progress = (angle, self._now)
        elif self._now - self._progress[1] > c.stall_timeout:
            self.abort(
                f"the door does not open: {math.degrees(angle):.1f} deg after "
                f"{c.stall_timeout:.0f} s without progress ({goal.strategy.value}, "
                f"{goal.pull_force:.0f} N)"
            )
            return
        if angle >= goal.target_angle:
            self._goto(Stage.RELEASE)
            return
        # Early repositioning: a joint within limit_margin of a position limit that has come
        # closer to it since this pull began. A repositioning restores the grasp-time posture,
        # so a joint that starts a pull near a limit (the DAUJ yaw at +25 deg of its +-30 when
        # the cart stands at a waist start of -25 deg) is near it after every repositioning;
        # counting it while it moves away repositioned once per degree of door.
        room = self._limit_room(sample.q)
        near_limit = bool(
            np.any((room < c.limit_margin) & (room < self._pull_limit_room - c.stall_angle))
        )
        moved = angle - self._last_reposition_angle
        scheduled = (
            angle >= self._next_reposition
            and goal.target_angle - angle > c.reposition_min_remaining
        )
        if scheduled or (near_limit and moved > 2.0 * c.stall_angle):
            self._next_reposition = angle + c.reposition_angle
            self._last_reposition_angle = angle
            self._goto(Stage.REPOSITION)

    def _reposition(self, sample: KinematicsSample, qdot: FloatArray, confirmed: bool) -> None:
        if not confirmed:
            return
        assert self._grasp_tool is not None
        if self._pending_service is None:  # the move is computed once, when it is requested
            self._cart_move = cart_move_to_restore(self._grasp_tool, sample.tool_pose)
        dx, dy, dyaw = self._cart_move
        reply = self._service(
            "cart", CartMoveRequest(dx, dy, dyaw, self.config.cart_speed), self.config.cart_timeout
        )
        if reply is None:
            return
        ok, message = reply
        if not ok:
            self.abort(f"repositioning failed: {message}")
            return
        # Count what the door turned while the cart did: the cart's turn by its odometry. The
        # commanded turn is streamed as a timed velocity profile, and a stall of the loop or
        # the sim lengthens or shortens it: with the commanded one the estimate jumped by the
        # difference at the next pull (the door ended at 24-36 deg for an estimate of 30).
        turned = self._cart_turned
        self.estimator.rebase(dyaw if turned is None else turned)
        self.estimator.update(sample.tool_pose[:3, :3])
        self._goto(Stage.PULL)

    def _release(self, sample: KinematicsSample, qdot: FloatArray, confirmed: bool) -> None:
        if not confirmed:
            return
        reply = self._service("release", ReleaseRequest(), self.config.service_timeout)
        if reply is None:
            return
        ok, message = reply
        if not ok:
            self.abort(f"release failed: {message}")
            return
        self._goto(Stage.DONE)
        self._result = TaskResult(
            True,
            self.estimator.angle,
            self._elapsed(),
            f"door opened to {math.degrees(self.estimator.angle):.1f} deg (target "
            f"{math.degrees(self.goal.target_angle):.1f} deg) with the "
            f"{self.goal.strategy.value} strategy",
        )
