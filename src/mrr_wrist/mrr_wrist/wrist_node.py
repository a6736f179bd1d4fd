"""The wrist node ``/mrr/wrist``: the DAUJ wrist as two joints on top of two motor drivers.

Interface (the same shape as a joint driver's, for two joints ``wrist_yaw``, ``wrist_pitch``):

- ``~/state`` (mrr_msgs/WristState) at the cycle rate: joint positions and rates through the
  DAUJ relations, joint torques estimated from the motor torques through (4-30) and flagged
  unreliable near the straight wrist, the common mode, faults, and both raw motor states;
- ``~/command`` (mrr_msgs/WristCommand): setpoints interpreted according to the mode, sent to
  the motors through (4-16)/(4-13) (POSITION) or (4-28) (torques), every cycle; one stamped at
  or before the last accepted ``~/set_mode`` (node clock) is dropped and counted, an unstamped
  one (zero stamp) is taken and reported once (:mod:`mrr_protocol.command_stamp`);
- ``~/set_mode`` (mrr_msgs/srv/SetMode): OFF, POSITION, TORQUE, PASSIVE (model-based friction
  compensation only), applied to both motors together; if one refuses, the other is put back;
- ``/diagnostics`` (diagnostic_msgs/DiagnosticArray) at 1 Hz.

It drives the motor modules' drivers (``/mrr/wrist_m1``, ``/mrr/wrist_m3`` by default) through
their ``~/command`` topics and ``~/set_mode`` services, and reads their ``~/state``. All logic
is in :mod:`mrr_wrist.wrist_core`; this file wires it to ROS.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mrr_protocol.command_stamp import UNSTAMPED, stale_after_switch, stamp_seconds
from mrr_ros_common.command_topic import CommandTopic
from mrr_ros_common.cycle_inputs import CycleInputs
from mrr_ros_common.executors import ignore_shutdown_race, quiet_shutdown
from mrr_ros_common.handoff import DeferredPublisher, HandOff
from mrr_ros_common.inbox import LoopInbox, LoopNotRunning, run_to_completion
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rclpy.timer import Timer

from mrr_msgs.msg import ModuleCommand, ModuleState, WristCommand, WristState
from mrr_msgs.srv import SetMode
from mrr_ros_common import DIAGNOSTICS_QOS, LATEST_BEST_EFFORT, LATEST_RELIABLE, QUEUED_RELIABLE
from mrr_wrist import dauj
from mrr_wrist import wrist_core as core
from mrr_wrist.exceptions import UnsupportedMode, WristError

#: Motor states: best effort, newest only. A best-effort subscription matches both reliable and
#: best-effort publishers, whatever the drivers choose.
MOTOR_STATE_QOS = LATEST_BEST_EFFORT
#: Our own state: reliable, newest only, so it reaches reliable and best-effort subscribers.
WRIST_STATE_QOS = LATEST_RELIABLE
#: Commands in and out: reliable, a short queue.
COMMAND_QOS = QUEUED_RELIABLE


@dataclass
class WristView:
    """The fields of a WristState, before it is a message (the cycle fills it)."""

    stamp: Any
    motors: list[Any]
    mode: int = 0
    position: list[float] = field(default_factory=lambda: [0.0, 0.0])
    velocity: list[float] = field(default_factory=lambda: [0.0, 0.0])
    torque: list[float] = field(default_factory=lambda: [0.0, 0.0])
    torque_reliable: bool = False
    condition_number: float = 0.0
    setpoint: list[float] = field(default_factory=lambda: [0.0, 0.0])
    torque_command: list[float] = field(default_factory=lambda: [0.0, 0.0])
    status: int = 0
    fault_code: int = 0
    fault_message: str = ""
    passive_strategy: str = ""
    joint_names: tuple[str, ...] = tuple(core.JOINT_NAMES)

    def to_msg(self, motor_msg: Callable[[Any], ModuleState] | None = None) -> WristState:
        """The WristState; ``motor_msg`` makes each motor state a ModuleState (None: they are)."""
        msg = WristState()
        msg.header.stamp = self.stamp
        msg.joint_names = list(self.joint_names)
        msg.motors = self.motors if motor_msg is None else [motor_msg(m) for m in self.motors]
        msg.mode = self.mode
        msg.position = self.position
        msg.velocity = self.velocity
        msg.torque = self.torque
        msg.torque_reliable = self.torque_reliable
        msg.condition_number = self.condition_number
        msg.setpoint = self.setpoint
        msg.torque_command = self.torque_command
        msg.status = self.status
        msg.fault_code = self.fault_code
        msg.fault_message = self.fault_message
        msg.passive_strategy = self.passive_strategy
        return msg


@dataclass
class Sensed:
    """What :meth:`WristNode.sense` found.

    The state's fields, and what :meth:`~WristNode.act` needs (None when the motor states were
    stale or the state not computable).
    """

    view: WristView
    samples: tuple[core.MotorSample, core.MotorSample] | None = None
    state: core.WristJointState | None = None


@dataclass(frozen=True)
class MotorPort:
    """A motor driver in the same process, for the arm controller.

    ``command.publish_values(setpoint, feedforward)``, and a ``set_mode`` client
    (``service_is_ready``, ``call_async``) answered within the call.
    """

    command: Any
    set_mode: Any


def _sample(msg: ModuleState) -> core.MotorSample:
    return core.MotorSample(
        position=float(msg.position),
        velocity=float(msg.velocity),
        torque=float(msg.torque),
        torque_command=float(msg.torque_command),
        setpoint=float(msg.setpoint),
        mode=int(msg.mode),
        status=int(msg.status),
        fault_code=int(msg.fault_code),
        fault_message=str(msg.fault_message),
        passive_strategy=str(msg.passive_strategy),
    )


class WristNode(Node):
    """ROS wiring of :mod:`mrr_wrist.wrist_core` (see the module docstring)."""

    def __init__(
        self,
        *,
        motor_ports: tuple[MotorPort, MotorPort] | None = None,
        handoff: HandOff | None = None,
        motor_msg: Callable[[Any], ModuleState] | None = None,
        inbox: LoopInbox | None = None,
        **kwargs: object,
    ) -> None:
        """Create the node; ``kwargs`` go to :class:`rclpy.node.Node` (e.g. ``context``).

        Standalone (``motor_ports`` None) the node talks to its two motor drivers over their
        topics and services and runs its own cycle timer. Hosted by the arm controller,
        ``motor_ports`` are the two drivers in the same process: the controller feeds their
        states (:meth:`on_motor_state`), runs :meth:`sense` and :meth:`act` on its loop, and
        ``handoff`` publishes what the cycle publishes. Their states may then be driver
        snapshots (the same fields as ModuleState): ``motor_msg`` makes them messages for
        ``~/state``'s ``motors``, on the hand-off's thread. ``inbox``: the controller's queue,
        drained by its loop, through which the callbacks reach the cycle's state
        (:mod:`mrr_ros_common.inbox`); standalone the node's own, unattached: its callbacks
        and its cycle timer share the inbox's lock.
        """
        super().__init__("wrist", namespace="/mrr", **kwargs)
        self.inbox = LoopInbox(self.get_fully_qualified_name()) if inbox is None else inbox
        self._phi = self._declare_float(
            "phi",
            dauj.DEFAULT_PHI,
            "inclination angle of the DAUJ oblique joint J2, rad (thesis ch. 4)",
            1e-3,
            math.pi / 4 - 1e-3,
            read_only=True,
        )
        self._limit = self._declare_float(
            "pitch_yaw_limit",
            dauj.PITCH_YAW_LIMIT,
            "POSITION setpoints beyond +-this pitch or yaw are refused, rad (thesis 6.2)",
            0.0,
            math.pi / 2 - 1e-3,
            read_only=True,
        )
        rate = self._declare_float(
            "control_rate",
            250.0,
            "cycle rate: state publication and motor commands, Hz",
            1.0,
            1000.0,
        )
        self._state_timeout = self._declare_float(
            "state_timeout", 0.1, "a motor state older than this is stale, s", 1e-3, 10.0
        )
        self._service_timeout = self._declare_float(
            "service_timeout",
            2.0,
            "longest wait for a motor driver's set_mode answer, s",
            0.01,
            30.0,
        )
        self._reliable_condition = self._declare_float(
            "reliable_condition",
            dauj.RELIABLE_CONDITION,
            "condition number of J2 J1 above which estimated joint torques are flagged unreliable",
            1.0,
            1e6,
        )
        self._torque_source = self.declare_parameter(
            "torque_source",
            "torque_command",
            ParameterDescriptor(
                description=(
                    "motor torque used for the (4-30) estimate: 'torque_command' (what the "
                    "motor module was told to apply) or 'torque' (its reported torque)"
                )
            ),
        ).value
        self._motor_strategy = str(
            self.declare_parameter(
                "motor_passive_strategy",
                core.WRIST_PASSIVE_STRATEGY,
                ParameterDescriptor(
                    description=(
                        "PASSIVE strategy of the two motors: 'model' (their drivers' friction "
                        "model) or 'torque_loop' (the motor modules' torque loops; their "
                        "drivers need torque_loop)"
                    ),
                    read_only=True,
                ),
            ).value
        )
        if self._motor_strategy not in core.MOTOR_PASSIVE_STRATEGIES:
            raise WristError(
                f"motor_passive_strategy '{self._motor_strategy}' is not one of "
                f"{', '.join(core.MOTOR_PASSIVE_STRATEGIES)}"
            )
        motor_nodes = self.declare_parameter(
            "motor_nodes",
            [f"/mrr/{name}" for name in core.MOTOR_NAMES],
            ParameterDescriptor(
                description="fully qualified names of the drivers of motors J1 and J3",
                read_only=True,
            ),
        ).value
        motor_zero = self.declare_parameter(
            "motor_zero",
            list(dauj.MOTOR_ZERO),
            ParameterDescriptor(
                description=(
                    "thesis motor angles (theta1, theta3) at which the two modules read zero, "
                    "rad; default the straight wrist (-pi/2, pi/2)"
                ),
                read_only=True,
            ),
        ).value
        if len(motor_zero) != 2:
            raise WristError(f"motor_zero must hold two angles, got {motor_zero}")
        self._zero: tuple[float, float] = (float(motor_zero[0]), float(motor_zero[1]))
        if len(motor_nodes) != 2 or self._torque_source not in core.TORQUE_SOURCES:
            raise WristError(
                f"motor_nodes must name two drivers (got {motor_nodes}) and torque_source be one "
                f"of {core.TORQUE_SOURCES} (got '{self._torque_source}')"
            )
        self._motor_nodes: tuple[str, str] = (motor_nodes[0], motor_nodes[1])
        self.add_on_set_parameters_callback(self._on_parameters)

        self._samples: list[core.MotorSample | None] = [None, None]
        self._raw: list[ModuleState] = [ModuleState(), ModuleState()]
        self._received: list[float | None] = [None, None]
        self._command: core.JointCommand | None = None
        self._command_mode: int | None = None
        self._command_reference: tuple[float, float] | None = None
        self._mode_change_busy = False
        self._switching_to: int | None = None  # mode of the set_mode in flight
        #: motors this node switched to POSITION because the other one faulted (motors_to_hold)
        self._held_for_fault: set[int] = set()
        self._spent_timers: list = []
        self._last_state: core.WristJointState | None = None
        self._counters = {
            "commands": 0,
            "rejected": 0,
            "cycles": 0,
            "stale_cycles": 0,
            "stale_after_switch": 0,
            "unstamped": 0,
        }
        #: the node clock's time (s) when the last set_mode succeeded: a ~/command stamped at
        #: or before it was sent for the mode before it (None: no switch yet)
        self._switched_at: float | None = None
        #: the switch whose stale commands were reported last; an unstamped command reported
        self._stale_reported_for: float | None = None
        self._unstamped_reported = False
        self._last_rejection = ""
        self._last_mode_change = ""

        self._client_group = ReentrantCallbackGroup()
        self._service_group = ReentrantCallbackGroup()
        self._hosted = motor_ports is not None
        self._handoff = handoff
        #: hosted: makes a motor's state (a driver snapshot) a ModuleState, on the hand-off
        self._motor_msg = motor_msg if motor_ports is not None and handoff is not None else None
        self._motor_cmd_pubs: list[Any]
        self._mode_clients: list[Any]
        # The motor states and the joint command are taken at the start of each cycle, not
        # dispatched by the executor: three 250 Hz topics woke it 750 times a second.
        self._inputs = CycleInputs(self)
        self._state_pub: Any = self.create_publisher(WristState, "~/state", WRIST_STATE_QOS)
        self._diag_pub: Any = self.create_publisher(
            DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS
        )
        self._cycle_timer: Timer | None = None
        if motor_ports is not None:
            self._motor_cmd_pubs = [port.command for port in motor_ports]
            self._mode_clients = [port.set_mode for port in motor_ports]
            if handoff is not None:
                self._state_pub = DeferredPublisher(self._state_pub, handoff)
                self._diag_pub = DeferredPublisher(self._diag_pub, handoff)
            # a joint command from outside the controller: the executor's thread, locked
            self.create_subscription(WristCommand, "~/command", self.on_command, COMMAND_QOS)
        else:
            self._motor_cmd_pubs = [
                CommandTopic(
                    self,
                    self.create_publisher(ModuleCommand, f"{node}/command", COMMAND_QOS),
                    ModuleCommand,
                )
                for node in self._motor_nodes
            ]
            self._mode_clients = [
                self.create_client(SetMode, f"{node}/set_mode", callback_group=self._client_group)
                for node in self._motor_nodes
            ]
            for index, node in enumerate(self._motor_nodes):
                self._inputs.subscribe(
                    ModuleState,
                    f"{node}/state",
                    self._make_state_callback(index),
                    MOTOR_STATE_QOS,
                )
            self._inputs.subscribe(WristCommand, "~/command", self._on_command, COMMAND_QOS)
            self._cycle_timer = self.create_timer(1.0 / rate, self._on_cycle)
        self.create_service(
            SetMode, "~/set_mode", self._on_set_mode_service, callback_group=self._service_group
        )
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"DAUJ wrist on {self._motor_nodes[0]} and {self._motor_nodes[1]}, "
            f"phi = {math.degrees(self._phi):.2f} deg, {rate:.0f} Hz"
        )

    # ------------------------------------------------------------------ parameters

    def _declare_float(
        self,
        name: str,
        default: float,
        description: str,
        low: float,
        high: float,
        *,
        read_only: bool = False,
    ) -> float:
        descriptor = ParameterDescriptor(
            description=description,
            read_only=read_only,
            floating_point_range=[FloatingPointRange(from_value=low, to_value=high)],
        )
        return float(self.declare_parameter(name, default, descriptor).value)

    def _on_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            if param.name == "torque_source" and param.value not in core.TORQUE_SOURCES:
                return SetParametersResult(
                    successful=False,
                    reason=f"torque_source must be one of {core.TORQUE_SOURCES}",
                )
        try:
            self.inbox.call(self._apply_parameters, params)
        except LoopNotRunning as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        # on the loop (hosted) or under the cycle's lock: the cycle reads these
        for param in params:
            if param.name == "state_timeout":
                self._state_timeout = float(param.value)
            elif param.name == "service_timeout":
                self._service_timeout = float(param.value)
            elif param.name == "reliable_condition":
                self._reliable_condition = float(param.value)
            elif param.name == "torque_source":
                self._torque_source = str(param.value)
            elif param.name == "control_rate" and self._cycle_timer is not None:
                # (hosted, the arm controller's loop sets the pace: its drivers' control_rate)
                self._cycle_timer.timer_period_ns = int(1e9 / float(param.value))

    # ------------------------------------------------------------------ inputs

    def _make_state_callback(self, index: int) -> Callable[[ModuleState], None]:
        def callback(msg: ModuleState) -> None:
            self.on_motor_state(index, msg)

        return callback

    def on_motor_state(self, index: int, msg: Any) -> None:
        """The state of motor ``index`` (0: J1, 1: J3), just read (the cycle's thread).

        A ModuleState, or (hosted) a driver snapshot with the same fields.
        """
        self._samples[index] = _sample(msg)
        self._raw[index] = msg
        self._received[index] = time.monotonic()

    def _fresh_samples(self) -> tuple[core.MotorSample, core.MotorSample] | str:
        """Both motor samples, or the reason they cannot be used."""
        now = time.monotonic()
        for index, node in enumerate(self._motor_nodes):
            received = self._received[index]
            if received is None:
                return f"no state from {node} yet"
            if now - received > self._state_timeout:
                return (
                    f"state of {node} is {now - received:.3f} s old "
                    f"(timeout {self._state_timeout:.3f} s)"
                )
        m1, m3 = self._samples
        if m1 is None or m3 is None:
            return "motor states missing"
        return m1, m3

    def _reject(self, reason: str) -> None:
        self._counters["rejected"] += 1
        self._last_rejection = reason
        self.get_logger().warning(f"wrist command rejected: {reason}", throttle_duration_sec=1.0)

    def on_command(self, msg: WristCommand) -> None:
        """A ~/command message (its topic, or a node of the same process)."""
        try:
            self.inbox.call(self._on_command, msg)
        except LoopNotRunning as exc:
            self._reject(str(exc))

    def _on_command(self, msg: WristCommand) -> None:
        stamp = stamp_seconds(msg.header.stamp.sec, msg.header.stamp.nanosec)
        self._command_values(msg.setpoint, msg.feedforward_torque, stamp)

    def command_values(self, setpoint: Sequence[float], feedforward: Sequence[float]) -> None:
        """A joint command's values (a node of the same process: no message)."""
        try:
            self.inbox.call(self._command_values, setpoint, feedforward)
        except LoopNotRunning as exc:
            self._reject(str(exc))

    def _command_values(
        self,
        setpoint: Sequence[float],
        feedforward: Sequence[float],
        stamp: float | None = None,
    ) -> None:
        # on the loop (or under its lock); ``stamp``: the message's header stamp, s (None: a
        # node of the same process, in order with the mode changes on the loop)
        command = core.JointCommand(
            setpoint=(float(setpoint[0]), float(setpoint[1])),
            feedforward=(float(feedforward[0]), float(feedforward[1])),
        )
        if stamp == UNSTAMPED:
            self._counters["unstamped"] += 1
            if not self._unstamped_reported:
                self._unstamped_reported = True
                self.get_logger().warning(
                    "~/command messages with a zero header stamp: taken, but they cannot be "
                    "told from commands sent before a mode switch (stamp them with the node "
                    "clock; counted in /diagnostics, commands_unstamped)"
                )
        if not all(math.isfinite(v) for v in (*command.setpoint, *command.feedforward)):
            self._reject(f"non-finite value in {command}")
            return
        switched_at = self._switched_at
        if stale_after_switch(stamp, switched_at):
            self._counters["stale_after_switch"] += 1
            self._counters["rejected"] += 1
            self._last_rejection = (
                f"command stamped {stamp:.3f} s, not after the last mode switch at "
                f"{switched_at:.3f} s: meant for the mode before it, dropped"
            )
            if switched_at != self._stale_reported_for:  # once per switch
                self._stale_reported_for = switched_at
                self.get_logger().warning(
                    f"wrist command rejected: {self._last_rejection} (counted in "
                    "/diagnostics, commands_stale_after_switch; reported once per switch)"
                )
            return
        samples = self._fresh_samples()
        if isinstance(samples, str):
            self._reject(samples)
            return
        if self._mode_change_busy:
            self._reject("mode change in progress")
            return
        m1, m3 = samples
        mode, message = core.combined_mode(m1, m3)
        if mode == core.Mode.POSITION:
            pitch, yaw = dauj.arm_joints_to_dauj(*command.setpoint)
            reason = dauj.workspace_violation(pitch, yaw, self._phi, self._limit)
            if reason is not None:
                self._reject(f"position setpoint {command.setpoint} rad: {reason}")
                return
        elif mode not in (core.Mode.TORQUE, core.Mode.PASSIVE):
            self._reject(f"wrist in {core.mode_name(mode)} takes no setpoints {message}".strip())
            return
        self._command = command
        self._command_mode = mode
        self._command_reference = (m1.position, m3.position)
        self._counters["commands"] += 1

    # ------------------------------------------------------------------ cycle

    def _on_cycle(self) -> None:
        # SIGINT may shut the context down between the wake and a publish
        with self.inbox.guard(), ignore_shutdown_race(self.context):
            self._cycle()

    def _cycle(self) -> None:
        self._inputs.take()  # motor states, then the joint command, in arrival order per topic
        self.act(self.sense())

    def sense(self) -> Sensed:
        """The joint state from the two motor states (the cycle's first half).

        Returns what :meth:`act` completes; its ``view`` (mode, positions, velocities,
        torques: WristState's fields, no message yet) is what the supervisor reads in the same
        cycle.
        """
        self._counters["cycles"] += 1
        view = WristView(stamp=self.get_clock().now().to_msg(), motors=list(self._raw))
        samples = self._fresh_samples()
        if isinstance(samples, str):
            self._counters["stale_cycles"] += 1
            view.mode = int(core.Mode.FAULT)
            view.status = core.STATUS_MODULE_LOST
            view.fault_code = core.FAULT_MODULE_LOST
            view.fault_message = samples
            self._last_state = None
            return Sensed(view)
        m1, m3 = samples
        try:
            state = core.joint_state(
                m1,
                m3,
                self._phi,
                reliable_condition=self._reliable_condition,
                torque_source=self._torque_source,
                zero=self._zero,
                switching_to=self._switching_to,
                passive_strategy=self._motor_strategy,
            )
        except (WristError, ValueError) as exc:
            view.mode = int(core.Mode.FAULT)
            view.fault_message = f"wrist state not computable: {exc}"
            self.get_logger().error(view.fault_message, throttle_duration_sec=1.0)
            return Sensed(view)
        self._last_state = state
        view.mode = state.mode
        view.position = list(state.position)
        view.velocity = list(state.velocity)
        view.torque = list(state.torque)
        view.torque_reliable = state.torque_reliable
        view.condition_number = min(state.condition_number, 1e300)
        view.status = state.status
        view.fault_code = state.fault_code
        view.fault_message = state.fault_message
        view.passive_strategy = state.passive_strategy
        return Sensed(view, (m1, m3), state)

    def act(self, sensed: Sensed) -> None:
        """Send the held joint command to the motors, then publish the state (second half)."""
        view = sensed.view
        self._hold_driven_motors(view.mode)
        if sensed.samples is not None and sensed.state is not None:
            m1, m3 = sensed.samples
            mode = sensed.state.mode
            setpoint = core.held_setpoint(mode, m1, m3, self._phi, self._zero)
            joint_torque = (0.0, 0.0)
            plan = self._forward_command(mode, m1, m3)
            if plan is not None:
                setpoint, joint_torque = plan.joint_setpoint, plan.joint_torque
            view.setpoint = [float(v) for v in setpoint]
            view.torque_command = [float(v) for v in joint_torque]
        convert = self._motor_msg
        if convert is None:
            self._state_pub.publish(view.to_msg())
            return
        # hosted: the motors' states are driver snapshots; the message is made on the hand-off
        publish = self._state_pub.publisher.publish
        assert self._handoff is not None
        self._handoff.post(lambda: publish(view.to_msg(convert)))

    def _hold_driven_motors(self, wrist_mode: int) -> None:
        """A motor failed: every other motor still driven holds where it is, once per fault."""
        if wrist_mode != core.Mode.FAULT:  # every cycle of a healthy wrist: nothing to work out
            self._held_for_fault.clear()
            return
        now = time.monotonic()
        samples = (self._samples[0], self._samples[1])
        failed = tuple(
            sample is None
            or sample.mode == core.Mode.FAULT
            or received is None
            or now - received > self._state_timeout
            for sample, received in zip(samples, self._received, strict=True)
        )
        if not any(failed):
            self._held_for_fault.clear()
            return
        for index in core.motors_to_hold(samples, (failed[0], failed[1])):
            if index in self._held_for_fault or self._mode_change_busy:
                continue
            self._held_for_fault.add(index)
            self._command = None  # the joint command is for both motors: void
            self.get_logger().error(
                f"wrist in FAULT: holding {self._motor_nodes[index]} where it is (a DAUJ "
                "wrist cannot be driven on one motor)"
            )
            self._start_set_mode(index, core.Mode.POSITION, "")

    def _forward_command(
        self, mode: int, m1: core.MotorSample, m3: core.MotorSample
    ) -> core.MotorCommandPlan | None:
        """Send the held joint command to both motors, mapped at the present configuration."""
        if self._command is None or self._command_mode != mode or self._mode_change_busy:
            return None
        try:
            plan = core.motor_commands(
                mode,
                self._command,
                m1,
                m3,
                self._phi,
                limit=self._limit,
                position_reference=self._command_reference,
                zero=self._zero,
            )
        except (WristError, ValueError) as exc:
            self._command = None
            self._reject(str(exc))
            return None
        if plan is None:
            return None
        for port, motor_command in zip(self._motor_cmd_pubs, plan.motors, strict=True):
            port.publish_values(
                float(motor_command.setpoint), float(motor_command.feedforward_torque)
            )
        return plan

    # ------------------------------------------------------------------ modes

    def _start_set_mode(self, index: int, mode: core.Mode, strategy: str) -> Future:
        """Ask one motor driver to switch; the returned future yields a MotorModeResult."""
        result = Future()
        client = self._mode_clients[index]
        if not client.service_is_ready():
            result.set_result(
                core.MotorModeResult("unavailable", f"service {client.srv_name} not available")
            )
            return result
        request = SetMode.Request()
        request.mode = int(mode)
        request.passive_strategy = strategy
        request.motion_trend = 0
        call = client.call_async(request)
        if call.done():  # a driver in the same process answers within the call
            response = call.result()
            outcome = "ok" if response.success else "refused"
            result.set_result(core.MotorModeResult(outcome, str(response.message)))
            return result
        timeout = self._service_timeout

        def on_timeout() -> None:
            timer.cancel()
            if not result.done():
                client.remove_pending_request(call)
                result.set_result(
                    core.MotorModeResult(
                        "timeout", f"no answer from {client.srv_name} within {timeout:.2f} s"
                    )
                )

        def on_done(done: Future) -> None:
            timer.cancel()
            if result.done():
                return
            if done.cancelled():
                result.set_result(core.MotorModeResult("timeout", "request cancelled"))
                return
            response = done.result()
            outcome = "ok" if response.success else "refused"
            result.set_result(core.MotorModeResult(outcome, str(response.message)))

        timer = self.create_timer(timeout, on_timeout, callback_group=self._client_group)
        # Destroyed when the mode change ends, never from inside its own callback.
        self._spent_timers.append(timer)
        call.add_done_callback(on_done)
        return result

    async def _on_set_mode_service(
        self, request: SetMode.Request, response: SetMode.Response
    ) -> SetMode.Response:
        if not self.inbox.attached:
            return await self.on_set_mode(request, response)
        # hosted: the whole change runs on the loop, at the top of a cycle, so both motors'
        # mode changes are in their cores before that cycle writes its frames
        change = self.on_set_mode(request, response)
        try:
            return self.inbox.call(run_to_completion, change, "wrist set_mode")
        except (LoopNotRunning, RuntimeError) as exc:
            change.close()  # never started if the loop did not take it
            return self._answer(response, False, f"wrist mode unchanged: {exc}")

    async def on_set_mode(
        self, request: SetMode.Request, response: SetMode.Response
    ) -> SetMode.Response:
        """~/set_mode (its service, or the supervisor in the same process)."""
        try:
            mode, strategy = core.validate_mode_request(
                int(request.mode),
                str(request.passive_strategy),
                int(request.motion_trend),
                self._motor_strategy,
            )
        except UnsupportedMode as exc:
            return self._answer(response, False, str(exc))
        with self.inbox.guard():  # never held across an await
            if self._mode_change_busy:
                return self._answer(response, False, "another wrist mode change is in progress")
            samples = self._fresh_samples()
            if isinstance(samples, str):
                return self._answer(response, False, f"wrist mode unchanged: {samples}")
            m1, m3 = samples
            change = core.ModeChange(
                mode, strategy, (m1.mode, m3.mode), (m1.passive_strategy, m3.passive_strategy)
            )
            self._mode_change_busy = True
            self._switching_to = int(mode)
        try:
            pending = [self._start_set_mode(i, mode, strategy) for i in range(2)]
            results = (await pending[0], await pending[1])
            outcome = change.conclude(results)
            if outcome.success:
                with self.inbox.guard():
                    self._command = None
                    # the node clock, the one ~/command stamps use
                    now = self.get_clock().now().nanoseconds
                    self._switched_at = stamp_seconds(*divmod(now, 1_000_000_000))
                return self._answer(response, True, outcome.message)
            back = {
                i: self._start_set_mode(i, *change.rollback_request(i)) for i in outcome.rollback
            }
            rollback_results = {i: await future for i, future in back.items()}
            return self._answer(
                response, False, change.describe_rollback(outcome, rollback_results)
            )
        finally:
            with self.inbox.guard():
                self._mode_change_busy = False
                self._switching_to = None
            # the calls' timeout timers: all answered or timed out by now, and this is not
            # one of their own callbacks
            while self._spent_timers:
                self.destroy_timer(self._spent_timers.pop())

    def _answer(self, response: SetMode.Response, success: bool, message: str) -> SetMode.Response:
        response.success = success
        response.message = message
        self._last_mode_change = message
        if success:
            self.get_logger().info(message)
        else:
            self.get_logger().warning(f"set_mode: {message}")
        return response

    # ------------------------------------------------------------------ diagnostics

    def _publish_diagnostics(self) -> None:
        try:
            array = self.inbox.call(self._diagnostics)
        except LoopNotRunning as exc:
            self.get_logger().error(str(exc), throttle_duration_sec=5.0)
            return
        self._diag_pub.publish(array)

    def _diagnostics(self) -> DiagnosticArray:
        status = DiagnosticStatus()
        status.name = f"{self.get_fully_qualified_name()}: DAUJ wrist"
        status.hardware_id = ",".join(self._motor_nodes)
        state = self._last_state
        samples = self._fresh_samples()
        if isinstance(samples, str):
            status.level = DiagnosticStatus.ERROR
            status.message = samples
        elif state is not None and state.mode == core.Mode.FAULT:
            status.level = DiagnosticStatus.ERROR
            status.message = state.fault_message or "motor fault"
        elif state is not None and not state.torque_reliable:
            status.level = DiagnosticStatus.WARN
            status.message = "near the straight-wrist singularity: torque estimate unreliable"
        else:
            status.level = DiagnosticStatus.OK
            status.message = "ok"
        now = time.monotonic()
        values = {
            "mode": core.mode_name(state.mode) if state is not None else "unknown",
            "condition_number": f"{state.condition_number:.3g}" if state is not None else "",
            "torque_reliable": str(state.torque_reliable) if state is not None else "False",
            "commands_received": str(self._counters["commands"]),
            "commands_rejected": str(self._counters["rejected"]),
            "commands_stale_after_switch": str(self._counters["stale_after_switch"]),
            "commands_unstamped": str(self._counters["unstamped"]),
            "last_rejection": self._last_rejection,
            "cycles": str(self._counters["cycles"]),
            "stale_cycles": str(self._counters["stale_cycles"]),
            "last_mode_change": self._last_mode_change,
            "phi_deg": f"{math.degrees(self._phi):.3f}",
        }
        for node, received in zip(self._motor_nodes, self._received, strict=True):
            values[f"{node}_state_age_s"] = "" if received is None else f"{now - received:.4f}"
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        return array


def main(args: list[str] | None = None) -> None:
    """Run the wrist node."""
    rclpy.init(args=args)
    node = None
    try:
        node = WristNode()
        with quiet_shutdown():
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except WristError as exc:
        # A configuration error: explain it instead of a traceback.
        sys.stderr.write(f"wrist: {exc}\n")
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
