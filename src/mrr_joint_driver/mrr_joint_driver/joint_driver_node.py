"""ROS 2 node of one joint module: CAN <-> ~/state, ~/command, services, /diagnostics.

Thin wiring around :class:`~mrr_joint_driver.driver_core.DriverCore` (mode machine, watchdog,
clamping, counters) and :class:`~mrr_joint_driver.bus_link.BusLink` (python-can bus read once
per cycle, reopened with back-off). One node per module, named after it, in namespace ``/mrr``::

    ros2 run mrr_joint_driver joint_driver --ros-args -r __ns:=/mrr -r __node:=shoulder
        --params-file config/arm_modules.yaml  (one line)
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mrr_description
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mrr_model.friction import FrictionParams
from mrr_model.modules import module_class, module_classes, module_table
from mrr_protocol.codec import FaultCode, Request
from mrr_protocol.command_stamp import UNSTAMPED, stamp_seconds
from mrr_ros_common.control_process import freeze_startup, set_switch_interval
from mrr_ros_common.cycle_inputs import CycleInputs
from mrr_ros_common.executors import ignore_shutdown_race, quiet_shutdown
from mrr_ros_common.inbox import LoopInbox, LoopNotRunning
from mrr_ros_common.realtime import (
    SWITCH_INTERVAL,
    StallMonitor,
    describe_scheduling,
    make_realtime,
    make_threads_realtime,
    run_periodic,
)
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.task import Future
from std_srvs.srv import SetBool, Trigger

from mrr_joint_driver.bus_link import BusLink, Received
from mrr_joint_driver.driver_core import (
    DRIVER_STRATEGIES,
    DriverConfig,
    DriverCore,
    StateSnapshot,
)
from mrr_joint_driver.exceptions import ConfigError, DriverError
from mrr_msgs.msg import ModuleCommand, ModuleState
from mrr_msgs.srv import SetMode
from mrr_ros_common import DIAGNOSTICS_QOS, LATEST_BEST_EFFORT
from mrr_ros_common import descriptor as _descriptor

#: High-rate state: latest value wins, never queue stale states.
STATE_QOS = LATEST_BEST_EFFORT
#: Setpoint stream: latest value wins. Best effort so that both reliable and best-effort
#: publishers match (a reliable subscription would ignore best-effort publishers).
COMMAND_QOS = LATEST_BEST_EFFORT
#: At most one log line per this many seconds for refused commands (each is counted).
REFUSAL_LOG_PERIOD = 2.0


@dataclass(frozen=True)
class DriverSettings:
    """Everything a driver node reads from its parameters.

    Attributes:
        config: the core's configuration.
        module_type: module class (``large`` or ``mrr2``).
        nominal_friction: the driver's nominal friction model for PASSIVE.
        bus_kwargs: ``can.Bus`` keyword arguments (hop_limit 0 enforced for udp_multicast).
    """

    config: DriverConfig
    module_type: str
    nominal_friction: FrictionParams
    bus_kwargs: dict[str, Any]
    realtime_priority: int = 0


def declare_driver_parameters(node: Node) -> DriverSettings:
    """Declare every parameter of one joint driver on ``node`` and read them.

    The one place the driver's parameters are declared: the standalone ``joint_driver`` and the
    nodes hosted by ``joint_driver_container`` both call it. Defaults come from the module table
    (:func:`mrr_model.modules.module_table`, read from the ``assembly`` description) looked up
    by the ``module`` parameter (default: the node's name).

    Raises:
        ConfigError: a parameter value is invalid (the message names it).
    """
    p = node.declare_parameter
    assembly = p(
        "assembly",
        mrr_description.DEFAULT_ASSEMBLY,
        _descriptor("robot description (assembly) the module defaults come from", read_only=True),
    ).value
    try:
        table = module_table(str(assembly))
    except mrr_description.DescriptionError as exc:
        raise ConfigError("assembly", assembly, f"a known assembly ({exc})") from None
    module = p("module", node.get_name(), _descriptor("module name", read_only=True)).value
    spec = table.get(module)
    node_id = p(
        "node_id",
        spec.node_id if spec else 1,
        _descriptor("CAN node id of the module", read_only=True, int_range=(1, 127)),
    ).value
    module_type = p(
        "module_type",
        spec.module_type if spec else "mrr2",
        _descriptor("module class: large (150 N·m) or mrr2", read_only=True),
    ).value
    interface = p(
        "can.interface",
        "udp_multicast",
        _descriptor(
            "python-can interface (socketcan, virtual, udp_multicast, ...)", read_only=True
        ),
    ).value
    channel = p(
        "can.channel", "239.74.163.2", _descriptor("python-can channel", read_only=True)
    ).value
    bitrate = p(
        "can.bitrate",
        1_000_000,
        _descriptor("nominal bit rate, bit/s", read_only=True, int_range=(10_000, 1_000_000)),
    ).value
    extra = p(
        "can.extra_args",
        "{}",
        _descriptor("extra can.Bus keyword arguments as a JSON object", read_only=True),
    ).value
    port = p(
        "can.port",
        0,
        _descriptor(
            "udp_multicast port (0: python-can's default 43113)",
            read_only=True,
            int_range=(0, 65535),
        ),
    ).value
    if spec is not None:
        rating_default = spec.rated_torque
    elif module_type in module_classes():
        rating_default = module_class(module_type).rated_torque
    else:
        rating_default = 40.0  # refused below: the module class is checked with the friction
    rated_torque = p(
        "rated_torque",
        rating_default,
        _descriptor("rated output torque, N·m", float_range=(0.1, 327.0)),
    ).value
    position_min = p(
        "position_min", spec.position_min if spec else -math.pi, _descriptor("lower limit, rad")
    ).value
    position_max = p(
        "position_max", spec.position_max if spec else math.pi, _descriptor("upper limit, rad")
    ).value
    control_rate = p(
        "control_rate",
        250.0,
        _descriptor("cycle rate, Hz", read_only=True, float_range=(1.0, 2000.0)),
    ).value
    # The timeout defaults live in DriverConfig, the one place (PROTOCOL.md, "Timeouts").
    module_timeout = p(
        "module_timeout",
        DriverConfig.module_timeout,
        _descriptor(
            "no state for this long -> MODULE_LOST, s (0: two cycles + 35 ms)",
            float_range=(0.0, 10.0),
        ),
    ).value
    module_timeout_cycles = p(
        "module_timeout_cycles",
        DriverConfig.module_timeout_cycles,
        _descriptor(
            "consecutive on-time cycles without a state frame -> MODULE_LOST",
            int_range=(1, 1000),
        ),
    ).value
    module_watchdog_timeout = p(
        "module_watchdog_timeout",
        DriverConfig.module_watchdog_timeout,
        _descriptor(
            "module-side watchdog written to the module on connect, s",
            float_range=(0.002, 10.0),
        ),
    ).value
    module_hold_time = p(
        "module_hold_time",
        DriverConfig.module_hold_time,
        _descriptor(
            "after a fault the module holds its position this long, then brakes, s (its own "
            "watchdog and the driver's safe state alike)",
            float_range=(0.0, 60.0),
        ),
    ).value
    command_timeout = p(
        "command_timeout",
        DriverConfig.command_timeout,
        _descriptor(
            "in TORQUE a command is valid this long, s (0: two cycles + 35 ms); a commander "
            "that falls silent leaves the joint held, then braked (COMMAND_EXPIRED)",
            float_range=(0.0, 10.0),
        ),
    ).value
    request_timeout = p(
        "request_timeout",
        0.5,
        _descriptor("wait for the module's answer to a service, s", float_range=(0.01, 10.0)),
    ).value
    strategy = p(
        "passive_strategy",
        "model",
        _descriptor(f"default PASSIVE strategy, one of {', '.join(DRIVER_STRATEGIES)}"),
    ).value
    torque_friction_assist = p(
        "torque_friction_assist",
        False,
        _descriptor(
            "TORQUE mode: compensate the drive's friction with the PASSIVE compensator "
            "(passive_strategy), the wanted torque as its feed-forward",
            read_only=True,
        ),
    ).value
    torque_loop = p(
        "torque_loop",
        False,
        _descriptor(
            "TORQUE mode: the module tracks the command with its output torque sensor "
            "(COMMAND.torque_loop); excludes torque_friction_assist",
            read_only=True,
        ),
    ).value
    latency_window = p(
        "latency_window",
        5000,
        _descriptor(
            "command-to-state latency samples kept for the percentiles in /diagnostics",
            read_only=True,
            int_range=(10, 1_000_000),
        ),
    ).value
    status_interval = p(
        "status_interval",
        1,
        _descriptor(
            "lean cycle: the module sends STATUS after every Nth STATE only (and at once on a "
            "flag, mode or fault change); 1 = after every STATE (PROTOCOL.md, 'Lean cycle')",
            read_only=True,
            int_range=(1, 32),
        ),
    ).value
    realtime_priority = p(
        "realtime_priority",
        0,
        _descriptor(
            "SCHED_FIFO priority of the control thread, 1..99 (0: normal scheduling)",
            read_only=True,
            int_range=(0, 99),
        ),
    ).value
    friction_file = p(
        "friction_file",
        "",
        _descriptor(
            "YAML of the nominal friction model (FrictionParams.to_dict, bare or under "
            "'friction:' as identify-friction writes it); '' = built-in"
        ),
    ).value

    config = DriverConfig(
        module=module,
        node_id=int(node_id),
        rated_torque=float(rated_torque),
        position_min=float(position_min),
        position_max=float(position_max),
        control_rate=float(control_rate),
        module_timeout=float(module_timeout),
        module_timeout_cycles=int(module_timeout_cycles),
        request_timeout=float(request_timeout),
        module_watchdog_timeout=float(module_watchdog_timeout),
        module_hold_time=float(module_hold_time),
        command_timeout=float(command_timeout),
        passive_strategy=str(strategy),
        torque_friction_assist=bool(torque_friction_assist),
        torque_loop=bool(torque_loop),
        bitrate=float(bitrate),
        latency_window=int(latency_window),
        status_interval=int(status_interval),
    )
    nominal = _nominal_friction(str(module_type), str(friction_file))
    try:
        extra_args = json.loads(extra) if extra else {}
    except json.JSONDecodeError as exc:
        raise ConfigError("can.extra_args", extra, f"a JSON object ({exc})") from exc
    if not isinstance(extra_args, dict):
        raise ConfigError("can.extra_args", extra, "a JSON object")
    if interface == "udp_multicast" and int(extra_args.get("hop_limit", 0)) != 0:
        raise ConfigError("can.extra_args", extra, 'hop_limit 0 for udp_multicast ("hop_limit": 0)')
    bus_kwargs = {"interface": interface, "channel": channel, **extra_args}
    if interface == "udp_multicast":
        bus_kwargs["hop_limit"] = 0
        if port:
            bus_kwargs["port"] = int(port)
    if interface not in ("virtual", "udp_multicast"):
        bus_kwargs["bitrate"] = int(bitrate)
    return DriverSettings(config, str(module_type), nominal, bus_kwargs, int(realtime_priority))


def _run_now(work: Callable[[], object]) -> object:
    return work()


def _fault_name(code: int) -> str:
    try:
        return FaultCode(code).name
    except ValueError:
        return "unknown"


def _nominal_friction(module_type: str, friction_file: str) -> FrictionParams:
    if friction_file:
        try:
            data = yaml.safe_load(Path(friction_file).read_text(encoding="utf-8"))
            if isinstance(data, dict) and "friction" in data:
                data = data["friction"]  # `mrr experiment identify-friction`'s params YAML
            return FrictionParams.from_dict(data)
        except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
            raise ConfigError(
                "friction_file", friction_file, f"a readable friction YAML ({exc})"
            ) from exc
    if module_type not in module_classes():
        raise ConfigError("module_type", module_type, f"one of {sorted(module_classes())}")
    return module_class(module_type).nominal_friction


class JointDriverNode(Node):
    """Driver node of one joint module.

    Standalone (``send`` not given) the node owns its python-can bus (:class:`BusLink`) and its
    control thread. Hosted by a container or the arm controller (``send`` given) it owns
    neither: the host's control thread reads the bus at every deadline and passes this module's
    frames to :meth:`step` (or :meth:`read`, then :meth:`write`), and frames go out through
    ``send`` (or in the host's burst).

    Args:
        node_name: default node name (overridden by ``-r __node:=...``).
        send: the container's frame sender ``(arbitration_id, data) -> sent``; None: standalone.
        **kwargs: passed to ``rclpy.node.Node`` (context, namespace, cli_args, ...).
    """

    def __init__(
        self,
        node_name: str = "joint_driver",
        *,
        send: Callable[[int, bytes], bool] | None = None,
        commands_in_cycle: bool = True,
        inbox: LoopInbox | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(node_name, **kwargs)
        #: the callbacks' way into the core: run by the control loop at the top of a cycle
        #: (this node's own control thread, or the loop of the process hosting it)
        self.inbox = LoopInbox(self.get_fully_qualified_name()) if inbox is None else inbox
        self.settings = declare_driver_parameters(self)
        self.config = config = self.settings.config
        self.core = DriverCore(config, self.settings.nominal_friction)
        self.link: BusLink | None = None
        if send is None:
            self.link = BusLink(
                self.settings.bus_kwargs, self.on_bus_error, on_reopen=self.core.note_bus_reopened
            )
            send = self.link.send
        self._send = send
        #: runs the cycle's publications: at once here; the arm controller hands them off
        self.deliver: Callable[[Callable[[], object]], object] = _run_now
        self.state_pub = self.create_publisher(ModuleState, "~/state", STATE_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        # Commands are taken by the control cycle (step), not dispatched by the executor: at
        # 250 Hz per driver the executor's per-message wake cost more than the command itself.
        # In the arm controller (``commands_in_cycle`` false) the controller's own nodes command
        # the core within its loop, and a command from outside arrives on the executor.
        self._inputs = CycleInputs(self)
        if commands_in_cycle:
            self._inputs.subscribe(ModuleCommand, "~/command", self.on_command, COMMAND_QOS)
        else:
            self.create_subscription(ModuleCommand, "~/command", self.on_command, COMMAND_QOS)
        # The request services await the module's answer (completed by the control thread):
        # a reentrant group, so one waiting request never holds up other callbacks.
        services = ReentrantCallbackGroup()
        self.create_service(SetMode, "~/set_mode", self.on_set_mode)
        self.create_service(Trigger, "~/home", self._on_home, callback_group=services)
        self.create_service(Trigger, "~/clear_fault", self._on_clear_fault, callback_group=services)
        self.create_service(SetBool, "~/set_brake", self._on_set_brake, callback_group=services)
        self._waiting: dict[int, Future] = {}
        self._last_error_log = 0.0
        self.stall_monitor = StallMonitor()  # standalone: its own control loop
        self._last_refusal_log = -math.inf
        self._last_stale_log = -math.inf
        #: the switch (DriverCore.switched_at) whose stale commands were reported last
        self._stale_reported_for: float | None = None
        self._unstamped_reported = False
        # Wakes the executor when the control thread completes a request future.
        self._wake = self.create_guard_condition(lambda: None)
        self.create_timer(1.0, self._publish_diagnostics)
        # A fault goes to /diagnostics at once, not at the next 1 Hz tick: the control thread
        # logs it and wakes the executor, which publishes.
        self._diagnostics_now = self.create_guard_condition(self._publish_diagnostics)
        # The control cycle runs on its own thread with absolute deadlines rather than as an
        # rclpy timer: the Python executor costs several hundred µs per wake-up and adds jitter.
        # Hosted by a container, the container's single control thread steps this node.
        self._stop = threading.Event()
        #: the control thread's scheduling, for /diagnostics (set when the thread starts)
        self.scheduling = "not started"
        self._control: threading.Thread | None = None
        if self.link is not None:
            self.link.start()
            priority = self.settings.realtime_priority
            if priority > 1:
                # the threads beside the control thread one below it (make_threads_realtime)
                problem = make_threads_realtime(priority - 1)
                if problem is not None:
                    self.get_logger().warning(f"executor and middleware threads: {problem}")
            self._control = threading.Thread(target=self._control_loop, name="control", daemon=True)
            self._control.start()
        bus = self.settings.bus_kwargs
        self.get_logger().info(
            f"driver for module '{config.module}' (node id {config.node_id}, "
            f"{self.settings.module_type}, {config.rated_torque:g} N·m) on "
            f"{bus['interface']}:{bus['channel']} at {config.control_rate:g} Hz"
            + ("" if self.link is not None else " (hosted by a container)")
        )

    # ------------------------------------------------------------------ callbacks
    def on_bus_error(self, message: str) -> None:
        """A python-can error on this driver's bus (from any thread); the bus is reopened."""
        self.core.note_bus_error(message)
        now = time.monotonic()
        if now - self._last_error_log > 1.0:  # a failing bus may report every cycle
            self._last_error_log = now
            self.get_logger().error(f"CAN bus error: {message}; reopening with back-off")

    def _control_loop(self) -> None:
        problem = make_realtime(self.settings.realtime_priority)
        if problem is not None:
            self.get_logger().warning(f"control thread: {problem}")
        self.scheduling = describe_scheduling()
        self.inbox.attach()
        try:
            run_periodic(self.config.period, self._standalone_cycle, self._stop, self.context.ok)
        finally:
            self.inbox.detach()

    def _standalone_cycle(self) -> None:
        link = self.link
        assert link is not None  # only started standalone
        started = time.monotonic()
        self.inbox.drain()
        frames = link.drain()
        undecodable = link.take_undecodable()
        if undecodable:
            self.core.note_malformed(undecodable)
        self.step(frames)
        report = self.stall_monitor.check(started, time.monotonic())
        if report:
            self.get_logger().warning(report)

    def step(self, received: Iterable[Received]) -> None:
        """One control cycle: handle ``received`` (this module's frames), send, publish ~/state.

        Called from the control thread only (the node's own, or its container's).
        """
        self.take_inputs()
        self.read(received)
        for arbitration_id, data in self.write(time.monotonic()):
            self._send(arbitration_id, data)

    def take_inputs(self) -> None:
        """The commands that arrived on ~/command since the last cycle, in order."""
        self._inputs.take()

    def read(self, received: Iterable[Received]) -> None:
        """The cycle's first step: this module's frames into the core (the control thread)."""
        core = self.core
        with self.inbox.guard():
            for frame in received:
                core.on_frame(
                    frame.arbitration_id,
                    frame.data,
                    frame.timestamp,
                    is_extended_id=frame.is_extended_id,
                    is_error_frame=frame.is_error_frame,
                )

    def write(self, now: float, publish_state: bool = True) -> list[tuple[int, bytes]]:
        """The cycle's last step: the core's frames for this cycle (returned, not sent).

        Publishes ~/state (unless ``publish_state`` is false: the arm controller publishes the
        state it read), completes answered requests and reports fault transitions, through
        :attr:`deliver` (at once, or the arm controller's hand-off).
        """
        core = self.core
        completed = []
        with self.inbox.guard():
            frames = core.cycle(now)
            for token in list(self._waiting):
                result = core.poll_request(token, now)
                if result is not None:
                    completed.append((self._waiting.pop(token), result))
            snapshot = core.state() if publish_state else None
            faults = core.take_fault_events() if core.fault_events else []
        if snapshot is not None:
            msg = self.state_msg(snapshot)
            self.deliver(lambda: self._publish(self.state_pub, msg))
        if faults or completed:
            self.deliver(lambda: self._report(faults, completed))
        return frames

    def _report(self, faults: list[tuple[int, str]], completed: list) -> None:
        for code, message in faults:
            self.get_logger().error(
                f"module '{self.config.module}' (node {self.config.node_id}) FAULT, "
                f"code {code} ({_fault_name(code)}): {message}"
            )
        if faults:
            self._diagnostics_now.trigger()
        for future, result in completed:
            future.set_result(result)
        if completed:
            self._wake.trigger()

    def publish_state(self, msg: ModuleState) -> None:
        """Publish ``msg`` on ~/state (from any thread)."""
        self._publish(self.state_pub, msg)

    def _publish(self, publisher: Publisher, msg: object) -> None:
        # A SIGINT shuts the context down while the control thread may be publishing: that
        # last publish fails harmlessly; any other publish error is real and propagates.
        with ignore_shutdown_race(self.context):
            publisher.publish(msg)

    def state_msg(self, snapshot: StateSnapshot, stamp: Any = None) -> ModuleState:
        """~/state of ``snapshot`` (the core's :meth:`~DriverCore.state`).

        Stamped ``stamp`` (a builtin_interfaces/Time; None: now).
        """
        msg = ModuleState()
        msg.header.stamp = self.get_clock().now().to_msg() if stamp is None else stamp
        msg.header.frame_id = snapshot.module
        for field in (
            "module",
            "mode",
            "firmware_mode",
            "position",
            "velocity",
            "torque",
            "motor_current",
            "setpoint",
            "torque_command",
            "status",
            "fault_code",
            "fault_message",
            "passive_strategy",
        ):
            setattr(msg, field, getattr(snapshot, field))
        return msg

    def on_command(self, msg: ModuleCommand) -> None:
        """A ~/command message (its topic): its stamp orders it against the mode switches."""
        stamp = stamp_seconds(msg.header.stamp.sec, msg.header.stamp.nanosec)
        self.command_values(msg.setpoint, msg.feedforward_torque, stamp)
        if stamp == UNSTAMPED and not self._unstamped_reported:
            self._unstamped_reported = True
            self.get_logger().warn(
                "~/command messages with a zero header stamp: accepted, but they cannot be told "
                "from commands sent before a mode switch (stamp them with the node clock; "
                "counted in /diagnostics, commands_unstamped)"
            )

    def command_values(
        self, setpoint: float, feedforward: float, stamp: float | None = None
    ) -> None:
        """A command's values (~/command, or a node of the same process: no message).

        ``stamp``: the message's header stamp, s (None: no message, in order on the loop).
        """
        try:
            accepted, reason, stale_switch = self.inbox.call(
                self._take_command, setpoint, feedforward, time.monotonic(), stamp
            )
        except LoopNotRunning as exc:
            accepted, reason, stale_switch = False, str(exc), None
        if stale_switch is not None:
            self._report_stale(reason, stale_switch)
        elif not accepted:
            # Throttled here: rclpy's own throttle looks up the caller's source file on every
            # call, about 1 ms each in a py-spy profile: a quarter of a core at 250 refusals/s.
            now = time.monotonic()
            if now - self._last_refusal_log >= REFUSAL_LOG_PERIOD:
                self._last_refusal_log = now
                self.get_logger().warn(reason)

    def _take_command(
        self, setpoint: float, feedforward: float, now: float, stamp: float | None
    ) -> tuple[bool, str, float | None]:
        # on the loop: (accepted, reason, the switch's time if dropped as sent before it)
        core = self.core
        stale = core.counters.commands_stale_after_switch
        accepted, reason = core.command(setpoint, feedforward, now, stamp)
        if core.counters.commands_stale_after_switch == stale:
            return accepted, reason, None
        return accepted, reason, core.switched_at

    def _report_stale(self, reason: str, switched_at: float) -> None:
        """A command dropped as sent before a switch: logged once per switch, rate limited."""
        now = time.monotonic()
        if switched_at == self._stale_reported_for or now - self._last_stale_log < (
            REFUSAL_LOG_PERIOD
        ):
            return
        self._stale_reported_for = switched_at
        self._last_stale_log = now
        self.get_logger().warn(
            f"{reason} (counted in /diagnostics, commands_stale_after_switch; reported once "
            "per switch)"
        )

    def _set_mode_now(self, mode: int, strategy: str, trend: int) -> tuple[bool, str]:
        # on the loop: the switch's time on the node clock, the one ~/command stamps use
        stamp = stamp_seconds(*divmod(self.get_clock().now().nanoseconds, 1_000_000_000))
        return self.core.set_mode(mode, strategy, trend, stamp)

    def on_set_mode(self, request: SetMode.Request, response: SetMode.Response) -> SetMode.Response:
        """~/set_mode (its service, or a node of the same process): answered at once."""
        try:
            response.success, response.message = self.inbox.call(
                self._set_mode_now, request.mode, request.passive_strategy, request.motion_trend
            )
        except (DriverError, LoopNotRunning) as exc:
            response.success, response.message = False, str(exc)
        if not response.success:
            self.get_logger().warn(f"set_mode refused: {response.message}")
        return response

    async def _request(self, request: Request, argument: int = 0) -> tuple[bool, str]:
        future = Future()
        try:
            ok, message = self.inbox.call(self._start_request, future, request, argument)
        except LoopNotRunning as exc:
            return False, str(exc)
        if not ok:
            return False, message
        return await future

    def _start_request(self, future: Future, request: Request, argument: int) -> tuple[bool, str]:
        # on the loop: the request's frames go out now, its answer completes ``future``
        token, frames, message = self.core.start_request(request, time.monotonic(), argument)
        if token is None:
            return False, message
        for arbitration_id, data in frames:
            if not self._send(arbitration_id, data):
                self.core.poll_request(token, math.inf)  # discard
                return False, f"bus error while sending the request: {self.core.bus_error}"
        self._waiting[token] = future
        return True, ""

    async def _on_home(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        del request
        response.success, response.message = await self._request(Request.HOME)
        return response

    async def _on_clear_fault(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        del request
        response.success, response.message = await self._request(Request.CLEAR_FAULT)
        return response

    async def _on_set_brake(
        self, request: SetBool.Request, response: SetBool.Response
    ) -> SetBool.Response:
        response.success, response.message = await self._request(
            Request.SET_BRAKE, 1 if request.data else 0
        )
        return response

    def _publish_diagnostics(self) -> None:
        # the dear parts outside the lock the control thread takes every cycle
        now = time.monotonic()
        load = self.core.bus_load(now)
        try:
            samples = self.inbox.call(list, self.core.latencies)
            latency = self.core.latency_percentiles(samples)
            level, summary, values = self.inbox.call(self.core.diagnostics, now, load, latency)
        except LoopNotRunning as exc:
            self.get_logger().error(str(exc), throttle_duration_sec=5.0)
            return
        status = DiagnosticStatus()
        status.level = bytes([level])
        status.name = f"mrr/{self.config.module}: joint driver"
        status.hardware_id = f"can node {self.config.node_id}"
        status.message = summary
        values["scheduling"] = self.scheduling
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        self._publish(self.diag_pub, array)

    def destroy_node(self) -> None:
        """Stop the control thread and close the bus (when standalone) before the node goes."""
        self._stop.set()
        if self._control is not None and self._control.is_alive():
            self._control.join(timeout=1.0)
        if self.link is not None:
            # shutdown is a safe state: the module holds (then its watchdog brakes it)
            frames = self.core.shutdown_frames(time.monotonic())
            for arbitration_id, data in frames:
                self.link.send(arbitration_id, data)
            if frames:
                self.get_logger().info(
                    f"commanded module '{self.config.module}' to hold before exit"
                )
            self.link.close()
        self._inputs.destroy()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Entry point ``joint_driver``."""
    set_switch_interval(SWITCH_INTERVAL)
    rclpy.init(args=args)
    node = None
    try:
        node = JointDriverNode()
        # What is built so far lives as long as the process: keep it out of the cyclic
        # collector, whose full passes over it took ~14 ms (3.5 cycles at 250 Hz).
        freeze_startup()
        with quiet_shutdown():
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except DriverError as exc:
        # a configuration error: explain it, no traceback
        if node is None:
            rclpy.logging.get_logger("joint_driver").fatal(str(exc))
        raise SystemExit(2) from None
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
