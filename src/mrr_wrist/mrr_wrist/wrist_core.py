"""The wrist node's logic without ROS: two motor modules in, two arm joints out.

The supervisor sees the DAUJ wrist as the joints ``wrist_yaw`` and ``wrist_pitch`` (URDF order,
index 0 and 1). The motors are the modules ``wrist_m1`` (theta1) and ``wrist_m3`` (theta3) of
thesis ch. 4. This module turns motor states into a joint state and joint commands into motor
commands with :mod:`mrr_wrist.dauj`:

- positions through :func:`~mrr_wrist.dauj.forward` and :func:`~mrr_wrist.dauj.inverse`;
- commanded torques through (4-28), at the measured motor configuration;
- "measured" joint torques estimated from the motor torques through (4-30), damped and flagged
  unreliable near the straight wrist: the wrist has position sensors only (thesis 6.1);
- working modes applied to both motors together, with a rollback plan if one refuses.

Mode numbers are those of ``mrr_msgs/ModuleState`` (OFF 0, POSITION 1, TORQUE 2, PASSIVE 3,
HOMING 4, FAULT 5); they are repeated here so the core stays free of ROS imports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

from mrr_protocol.codec import STATUS_BITS, FaultCode, Mode

from mrr_wrist import dauj
from mrr_wrist.exceptions import UnsupportedMode

#: Arm joints of the wrist, in URDF order (index 0, 1 of every two-element field).
JOINT_NAMES: Final[tuple[str, str]] = ("wrist_yaw", "wrist_pitch")
#: Motor modules of the wrist: J1 (theta1) and J3 (theta3) of thesis ch. 4.
MOTOR_NAMES: Final[tuple[str, str]] = ("wrist_m1", "wrist_m3")
#: The only passive-mode strategy the wrist supports: model-based friction compensation.
WRIST_PASSIVE_STRATEGY: Final[str] = "model"
#: PASSIVE strategies the wrist can ask of its motors (``motor_passive_strategy``).
MOTOR_PASSIVE_STRATEGIES: Final[tuple[str, ...]] = ("model", "torque_loop")
#: Where the motor torque used by the (4-30) estimate comes from (see :func:`joint_state`).
TORQUE_SOURCES: Final[tuple[str, str]] = ("torque_command", "torque")


#: Modes a ``set_mode`` request may ask for (``mrr_msgs/srv/SetMode``).
SETTABLE_MODES: Final[frozenset[Mode]] = frozenset(
    {Mode.OFF, Mode.POSITION, Mode.TORQUE, Mode.PASSIVE}
)

#: ``ModuleState.STATUS_MODULE_LOST`` and the fault codes it reports for stale motor states.
STATUS_MODULE_LOST: Final[int] = STATUS_BITS["module_lost"]
FAULT_NONE: Final[int] = int(FaultCode.NONE)
FAULT_MODULE_LOST: Final[int] = int(FaultCode.MODULE_LOST)


def mode_name(mode: int) -> str:
    """Name of a mode number, or ``mode <n>`` for an unknown one."""
    try:
        return Mode(mode).name
    except ValueError:
        return f"mode {mode}"


@dataclass(frozen=True)
class MotorSample:
    """The part of one motor module's state the wrist uses (``mrr_msgs/ModuleState``).

    Attributes:
        position: module angle q, rad (multi-turn); the thesis's theta is q + zero
            (:data:`mrr_wrist.dauj.MOTOR_ZERO` by default).
        velocity: motor rate, rad/s.
        torque: torque the module reports as measured, N·m.
        torque_command: total torque last sent to the module, N·m.
        setpoint: the module's active setpoint (rad in POSITION, N·m in TORQUE).
        mode: the module's working mode (:class:`Mode` number).
        status: ``STATUS_*`` bits.
        fault_code: ``FAULT_*`` code.
        fault_message: the module's reason, empty when healthy.
        passive_strategy: passive strategy in effect, when PASSIVE.
    """

    position: float
    velocity: float
    torque: float
    torque_command: float
    setpoint: float
    mode: int
    status: int = 0
    fault_code: int = FAULT_NONE
    fault_message: str = ""
    passive_strategy: str = ""

    def motor_torque(self, source: str) -> float:
        """Motor torque for the (4-30) estimate, N·m, from ``torque_command`` or ``torque``."""
        if source == "torque_command":
            return self.torque_command
        if source == "torque":
            return self.torque
        raise ValueError(f"unknown motor torque source '{source}'; known: {TORQUE_SOURCES}")


@dataclass(frozen=True)
class JointCommand:
    """A wrist command in joint space (``mrr_msgs/WristCommand``), URDF order (yaw, pitch).

    Attributes:
        setpoint: POSITION: joint angles, rad; TORQUE: joint torques, N·m; else ignored.
        feedforward: joint torques added in POSITION, TORQUE and PASSIVE, N·m.
    """

    setpoint: tuple[float, float]
    feedforward: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class MotorCommand:
    """A command for one motor module (``mrr_msgs/ModuleCommand``).

    Attributes:
        setpoint: POSITION: motor angle, rad; TORQUE: motor torque, N·m; else 0.
        feedforward_torque: motor torque added by the module's driver, N·m.
    """

    setpoint: float
    feedforward_torque: float


@dataclass(frozen=True)
class WristJointState:
    """The wrist as two joints, URDF order (yaw, pitch).

    Attributes:
        mode: common working mode (:class:`Mode` number).
        position: joint angles, rad.
        velocity: joint rates, rad/s.
        torque: joint torques estimated from the motor torques through (4-30), N·m.
        torque_reliable: False near the straight wrist (see ``condition_number``).
        condition_number: of J2 J1 at the measured motor angles.
        status: OR of both motors' ``STATUS_*`` bits.
        fault_code: first motor fault code, ``FAULT_NONE`` when healthy.
        fault_message: explanation of the fault or of a mode disagreement, or empty.
        passive_strategy: "model" in PASSIVE, else empty.
    """

    mode: int
    position: tuple[float, float]
    velocity: tuple[float, float]
    torque: tuple[float, float]
    torque_reliable: bool
    condition_number: float
    status: int
    fault_code: int
    fault_message: str
    passive_strategy: str


def combined_mode(
    m1: MotorSample, m3: MotorSample, switching_to: int | None = None
) -> tuple[int, str]:
    """Working mode of the wrist from its two motors.

    Args:
        m1: state of ``wrist_m1``.
        m3: state of ``wrist_m3``.
        switching_to: the mode the wrist's own ``set_mode`` is switching the motors to, while
            that call is in flight (the motors answer one after the other).

    Returns:
        (mode, message): FAULT if either motor is faulted; the motors' mode if they agree;
        while switching, with one motor already in ``switching_to``, the other motor's mode
        (the wrist's mode until both have switched; no commands are forwarded meanwhile);
        otherwise FAULT with a message naming both modes (a wrist with its motors in different
        modes cannot be commanded as two joints).
    """
    for name, motor in zip(MOTOR_NAMES, (m1, m3), strict=True):
        if motor.mode == Mode.FAULT:
            reason = motor.fault_message or f"fault code {motor.fault_code}"
            return int(Mode.FAULT), f"{name} in FAULT: {reason}"
    if m1.mode == m3.mode:
        return int(m1.mode), ""
    if switching_to is not None and switching_to in (m1.mode, m3.mode):
        previous = m3.mode if m1.mode == switching_to else m1.mode
        return int(previous), f"switching to {mode_name(switching_to)}"
    return int(Mode.FAULT), (
        f"motor modes disagree: {MOTOR_NAMES[0]} {mode_name(m1.mode)}, "
        f"{MOTOR_NAMES[1]} {mode_name(m3.mode)}"
    )


#: Motor modes in which a motor is driven by the wrist's commands (a torque reaches it).
DRIVEN_MOTOR_MODES: Final[frozenset[Mode]] = frozenset({Mode.TORQUE, Mode.PASSIVE})


def motors_to_hold(
    motors: tuple[MotorSample | None, MotorSample | None], failed: tuple[bool, bool]
) -> tuple[int, ...]:
    """The motors (0: wrist_m1, 1: wrist_m3) to switch to POSITION, holding where they are.

    The DAUJ couples both motors into both joints ((4-11) to (4-30)): when one motor has
    failed (``failed``: in FAULT, or its state lost), a torque the other still applies drives
    both joints on its own. Each motor still driven (TORQUE or PASSIVE) is to hold at once;
    before, it kept its last torque until its driver's command expiry, 100 ms later (the fault
    campaign's garbage: 38 N at the knob). Motors that merely disagree (a switch or its
    rollback settling) are left alone.
    """
    if not any(failed):
        return ()
    return tuple(
        index
        for index, motor in enumerate(motors)
        if not failed[index] and motor is not None and motor.mode in DRIVEN_MOTOR_MODES
    )


def joint_state(
    m1: MotorSample,
    m3: MotorSample,
    phi: float = dauj.DEFAULT_PHI,
    *,
    reliable_condition: float = dauj.RELIABLE_CONDITION,
    torque_source: str = "torque_command",
    zero: tuple[float, float] = dauj.MOTOR_ZERO,
    switching_to: int | None = None,
    passive_strategy: str = WRIST_PASSIVE_STRATEGY,
) -> WristJointState:
    """Compute the wrist's joint state from its motors' states.

    Args:
        m1: state of ``wrist_m1`` (theta1).
        m3: state of ``wrist_m3`` (theta3).
        phi: inclination angle of the oblique joint, rad.
        reliable_condition: condition number of J2 J1 above which the torque estimate is
            flagged unreliable.
        torque_source: "torque_command" (default: the torque the motor module was told to
            apply, which its torque loop tracks) or "torque" (the module's own measured torque,
            for motor modules that do carry a sensor).
        zero: thesis motor angles at module angle zero, rad.
        switching_to: mode of a ``set_mode`` in flight (see :func:`combined_mode`).
        passive_strategy: the motors' PASSIVE strategy, reported in PASSIVE.

    Returns:
        The joint state, URDF order (yaw, pitch).
    """
    theta1, theta3 = dauj.module_to_motor_angles(m1.position, m3.position, zero)
    pitch, yaw = dauj.forward(theta1, theta3, phi)
    pitch_rate, yaw_rate = dauj.output_velocities(theta1, theta3, m1.velocity, m3.velocity, phi)
    estimate = dauj.estimate_output_torques(
        theta1,
        theta3,
        m1.motor_torque(torque_source),
        m3.motor_torque(torque_source),
        phi,
        reliable_condition=reliable_condition,
    )
    mode, message = combined_mode(m1, m3, switching_to)
    fault_code = next(
        (m.fault_code for m in (m1, m3) if m.fault_code != FAULT_NONE),
        FAULT_NONE,
    )
    return WristJointState(
        mode=mode,
        position=dauj.dauj_to_arm_joints(pitch, yaw),
        velocity=dauj.dauj_to_arm_joints(pitch_rate, yaw_rate),
        torque=dauj.dauj_to_arm_joints(estimate.tau_pitch, estimate.tau_yaw),
        torque_reliable=estimate.reliable,
        condition_number=estimate.condition_number,
        status=int(m1.status) | int(m3.status),
        fault_code=int(fault_code),
        fault_message=message,
        passive_strategy=passive_strategy if mode == Mode.PASSIVE else "",
    )


def nearest_motor_solution(
    pitch: float,
    yaw: float,
    theta1_ref: float,
    theta3_ref: float,
    phi: float = dauj.DEFAULT_PHI,
) -> tuple[float, float]:
    """Motor angles for a pitch/yaw pair, closest to the present motor angles.

    Every output direction has two motor solutions modulo 2 pi per motor (the sign choice of
    (4-13)); the two meet on the straight wrist, so a wrist moving through it may continue on
    either. This picks, among both branches and all whole turns of each motor, the pair with
    the smallest squared motor displacement from (theta1_ref, theta3_ref), so that a position
    command never spins a motor by a needless turn.

    Args:
        pitch: DAUJ delta, rad.
        yaw: DAUJ gamma, rad.
        theta1_ref: present angle of motor J1, rad (multi-turn).
        theta3_ref: present angle of motor J3, rad (multi-turn).
        phi: inclination angle of the oblique joint, rad.

    Returns:
        (theta1, theta3), rad, multi-turn, near the reference.

    Raises:
        OutOfWorkspace: if the direction is out of the oblique joint's reach.
    """
    best = (math.nan, math.nan)
    best_cost = math.inf
    for branch in (1, -1):
        theta1, theta3 = dauj.inverse(pitch, yaw, phi, branch=branch)
        theta1 += 2.0 * math.pi * round((theta1_ref - theta1) / (2.0 * math.pi))
        theta3 += 2.0 * math.pi * round((theta3_ref - theta3) / (2.0 * math.pi))
        cost = (theta1 - theta1_ref) ** 2 + (theta3 - theta3_ref) ** 2
        if cost < best_cost:
            best, best_cost = (theta1, theta3), cost
    return best


@dataclass(frozen=True)
class MotorCommandPlan:
    """Motor commands for one control cycle.

    Attributes:
        motors: commands for ``wrist_m1`` and ``wrist_m3``.
        joint_setpoint: the joint setpoint in effect, URDF order (rad or N·m).
        joint_torque: total joint torque commanded, URDF order, N·m (TORQUE: setpoint +
            feedforward; otherwise feedforward).
    """

    motors: tuple[MotorCommand, MotorCommand]
    joint_setpoint: tuple[float, float]
    joint_torque: tuple[float, float]


def motor_commands(
    mode: int,
    command: JointCommand,
    m1: MotorSample,
    m3: MotorSample,
    phi: float = dauj.DEFAULT_PHI,
    *,
    limit: float = dauj.PITCH_YAW_LIMIT,
    position_reference: tuple[float, float] | None = None,
    zero: tuple[float, float] = dauj.MOTOR_ZERO,
) -> MotorCommandPlan | None:
    """Turn a joint command into motor commands at the measured motor configuration.

    - POSITION: the joint angles are checked against the workspace and mapped through
      :func:`nearest_motor_solution` ((4-16), (4-13)); the feedforward through (4-28).
    - TORQUE: setpoint and feedforward joint torques, each through (4-28).
    - PASSIVE: only the feedforward, through (4-28); the motor drivers add their own
      model-based friction compensation.
    - Any other mode: nothing to send (None).

    Args:
        mode: the wrist's working mode (:class:`Mode` number).
        command: joint command, URDF order (yaw, pitch).
        m1: present state of ``wrist_m1``.
        m3: present state of ``wrist_m3``.
        phi: inclination angle of the oblique joint, rad.
        limit: pitch and yaw limit for POSITION setpoints, rad.
        position_reference: module angles (rad) the POSITION solution is chosen near; default
            the measured ones. Pass the angles at the time the command arrived to keep the
            motor targets of one command fixed while the motors move.
        zero: thesis motor angles at module angle zero, rad. Motor setpoints are module
            angles (theta - zero).

    Returns:
        The plan, or None when the mode takes no setpoints.

    Raises:
        OutOfWorkspace: a POSITION setpoint outside the workspace.
        ValueError: a setpoint or feedforward that is not finite.
    """
    values = (*command.setpoint, *command.feedforward)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"wrist command has a non-finite value: {values}")
    theta1, theta3 = dauj.module_to_motor_angles(m1.position, m3.position, zero)
    ff_pitch, ff_yaw = dauj.arm_joints_to_dauj(*command.feedforward)
    ff1, ff3 = dauj.motor_torques(theta1, theta3, ff_pitch, ff_yaw, phi)  # eq. (4-28)
    if mode == Mode.POSITION:
        pitch, yaw = dauj.arm_joints_to_dauj(*command.setpoint)
        dauj.check_workspace(pitch, yaw, phi, limit)
        ref1, ref3 = (
            (theta1, theta3)
            if position_reference is None
            else dauj.module_to_motor_angles(*position_reference, zero)
        )
        target1, target3 = dauj.motor_to_module_angles(
            *nearest_motor_solution(pitch, yaw, ref1, ref3, phi), zero
        )
        return MotorCommandPlan(
            motors=(MotorCommand(target1, ff1), MotorCommand(target3, ff3)),
            joint_setpoint=command.setpoint,
            joint_torque=command.feedforward,
        )
    if mode == Mode.TORQUE:
        tau_pitch, tau_yaw = dauj.arm_joints_to_dauj(*command.setpoint)
        tau1, tau3 = dauj.motor_torques(theta1, theta3, tau_pitch, tau_yaw, phi)  # eq. (4-28)
        total = (
            command.setpoint[0] + command.feedforward[0],
            command.setpoint[1] + command.feedforward[1],
        )
        return MotorCommandPlan(
            motors=(MotorCommand(tau1, ff1), MotorCommand(tau3, ff3)),
            joint_setpoint=command.setpoint,
            joint_torque=total,
        )
    if mode == Mode.PASSIVE:
        return MotorCommandPlan(
            motors=(MotorCommand(0.0, ff1), MotorCommand(0.0, ff3)),
            joint_setpoint=(0.0, 0.0),
            joint_torque=command.feedforward,
        )
    return None


def held_setpoint(
    mode: int,
    m1: MotorSample,
    m3: MotorSample,
    phi: float = dauj.DEFAULT_PHI,
    zero: tuple[float, float] = dauj.MOTOR_ZERO,
) -> tuple[float, float]:
    """The joint setpoint the motors hold by themselves, before any wrist command arrives.

    After a bumpless mode switch the motor drivers hold their own setpoints (POSITION: the
    measured position, TORQUE: the torque applied). This expresses them as joint values.

    Args:
        mode: the wrist's working mode.
        m1: state of ``wrist_m1``.
        m3: state of ``wrist_m3``.
        phi: inclination angle of the oblique joint, rad.
        zero: thesis motor angles at module angle zero, rad.

    Returns:
        URDF order (yaw, pitch): rad in POSITION, N·m in TORQUE (through (4-30)), else zeros.
    """
    if mode == Mode.POSITION:
        held = dauj.module_to_motor_angles(m1.setpoint, m3.setpoint, zero)
        return dauj.dauj_to_arm_joints(*dauj.forward(*held, phi))
    if mode == Mode.TORQUE:
        theta1, theta3 = dauj.module_to_motor_angles(m1.position, m3.position, zero)
        tau = dauj.output_torques(theta1, theta3, m1.setpoint, m3.setpoint, phi)
        return dauj.dauj_to_arm_joints(*tau)
    return (0.0, 0.0)


# --------------------------------------------------------------------------------------------
# Mode changes of both motors together
# --------------------------------------------------------------------------------------------


def validate_mode_request(
    mode: int,
    passive_strategy: str,
    motion_trend: int,
    motor_strategy: str = WRIST_PASSIVE_STRATEGY,
) -> tuple[Mode, str]:
    """Check a wrist ``set_mode`` request and return (mode, strategy for the motors).

    Args:
        mode: requested mode number (``SetMode.MODE_*``).
        passive_strategy: requested strategy; only "" or "model" for the wrist.
        motion_trend: requested motion trend; must be 0 (the wrist's compensation is
            model-based and needs no trend).
        motor_strategy: the PASSIVE strategy the motors run: "model" (the drivers' friction
            model) or "torque_loop" (the motor modules' own torque loops, when their drivers
            have ``torque_loop``). Either needs no trend per motor.

    Returns:
        The mode and the strategy to send to both motors (``motor_strategy`` in PASSIVE,
        else "").

    Raises:
        UnsupportedMode: unknown or non-settable mode, or a strategy the wrist cannot run.
    """
    try:
        requested = Mode(mode)
    except ValueError:
        requested = None
    if requested not in SETTABLE_MODES:
        settable = ", ".join(f"{m.name} {int(m)}" for m in sorted(SETTABLE_MODES))
        raise UnsupportedMode(mode, f"unknown or not settable; settable modes: {settable}")
    if requested != Mode.PASSIVE:
        return requested, ""
    if passive_strategy not in ("", motor_strategy):
        raise UnsupportedMode(
            mode,
            f"passive strategy '{passive_strategy}' is not available on the wrist: its motion "
            "trend is not defined per motor and it has no joint torque sensor, so its motors "
            f"run '{motor_strategy}' (wrist parameter motor_passive_strategy)",
        )
    if motion_trend != 0:
        raise UnsupportedMode(
            mode,
            f"motion_trend {motion_trend} given, but the wrist's model-based compensation "
            "takes no trend",
        )
    return requested, motor_strategy


@dataclass(frozen=True)
class MotorModeResult:
    """Outcome of one motor's ``set_mode`` call.

    Attributes:
        outcome: "ok", "refused", "timeout" or "unavailable".
        message: the driver's message, or why there is none.
    """

    outcome: str
    message: str = ""

    @property
    def switched(self) -> bool:
        """True if the motor did switch."""
        return self.outcome == "ok"

    @property
    def may_have_switched(self) -> bool:
        """True if the motor switched or its answer never came (it may have switched)."""
        return self.outcome in ("ok", "timeout")


@dataclass(frozen=True)
class ModeChangeOutcome:
    """What to do after both motors answered a mode change.

    Attributes:
        success: True if both motors switched.
        rollback: indices (0: wrist_m1, 1: wrist_m3) of motors to put back.
        message: explanation for the service response.
    """

    success: bool
    rollback: tuple[int, ...]
    message: str


@dataclass(frozen=True)
class ModeChange:
    """A mode change of both wrist motors, with what to restore if one refuses.

    Attributes:
        target: the requested mode.
        strategy: the passive strategy sent with it ("model" or "").
        previous: each motor's mode before the change.
        previous_strategy: each motor's passive strategy before the change.
    """

    target: Mode
    strategy: str
    previous: tuple[int, int]
    previous_strategy: tuple[str, str]

    def rollback_request(self, index: int) -> tuple[Mode, str]:
        """Mode and strategy that put motor ``index`` back.

        A previous mode that cannot be requested (HOMING, FAULT) is replaced by POSITION,
        which holds the measured position.
        """
        try:
            previous = Mode(self.previous[index])
        except ValueError:
            previous = Mode.POSITION
        if previous not in SETTABLE_MODES:
            previous = Mode.POSITION
        strategy = self.previous_strategy[index] if previous == Mode.PASSIVE else ""
        return previous, strategy

    def conclude(self, results: tuple[MotorModeResult, MotorModeResult]) -> ModeChangeOutcome:
        """Decide from both answers: done, or put the motor(s) that moved back."""
        target = self.target.name
        if all(r.switched for r in results):
            return ModeChangeOutcome(True, (), f"wrist in {target} (both motors)")
        reasons = [
            f"{MOTOR_NAMES[i]} {r.outcome}: {r.message}".rstrip(": ")
            for i, r in enumerate(results)
            if not r.switched
        ]
        rollback = tuple(i for i, r in enumerate(results) if r.may_have_switched)
        return ModeChangeOutcome(
            False, rollback, f"wrist not switched to {target}: " + "; ".join(reasons)
        )

    def describe_rollback(
        self, outcome: ModeChangeOutcome, rollback_results: dict[int, MotorModeResult]
    ) -> str:
        """Final failure message: the reason plus what happened to the motors put back."""
        parts = [outcome.message]
        for index in outcome.rollback:
            mode, _ = self.rollback_request(index)
            result = rollback_results.get(index, MotorModeResult("timeout", "not answered"))
            if result.switched:
                parts.append(f"{MOTOR_NAMES[index]} put back to {mode.name}")
            else:
                parts.append(
                    f"{MOTOR_NAMES[index]} could NOT be put back to {mode.name} "
                    f"({result.outcome}: {result.message})"
                )
        return "; ".join(parts)
