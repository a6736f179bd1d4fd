"""The arm controller: the whole arm in one process, its force loop in one real-time thread.

One control thread runs every cycle, at the drivers' ``control_rate`` on the monotonic clock:

1. **read**: drain the CAN bus into every module's ``DriverCore``
   (:meth:`DriverContainer.read`); build each module's state;
2. **update**: the DAUJ wrist's joint state (:meth:`WristNode.sense`), the door task's step
   and the force law tau = J_b^T F_b + g(q) - D q_dot of (5.4)/(5.5)
   (:meth:`SupervisorNode.run_cycle`) on the states just read, the wrist's mapping of its joint
   command to the motors ((4-28), :meth:`WristNode.act`); every command and mode change goes
   straight into the cores (:mod:`mrr_arm_controller.in_process`), so a stage change switches
   all its joints in this cycle;
3. **write**: every module's frames out in one burst (:meth:`DriverContainer.write`).

The nodes are the ones the standalone executables run, with exactly their topics, services and
parameters: one ``/mrr/<module>`` per joint module, ``/mrr/wrist`` when the arm has the DAUJ
wrist, ``/mrr/supervisor`` with its ``open_door`` action. What they publish is built on the
loop and published from a hand-off thread (:class:`mrr_ros_common.handoff.HandOff`) that the
loop never waits on. Services, parameters, the action and the nodes' diagnostics run on the
executor's thread; they reach the cores through one queue (:class:`mrr_ros_common.inbox.LoopInbox`)
that the loop drains at the top of each cycle, before it reads the bus. The loop takes no lock.

Time: the loop runs on the monotonic clock. With ``use_sim_time`` the hosted nodes' clocks (their
stamps, the task's time) follow the sim: the controller's own node holds the one /clock
subscription (on an executor of its own), and each cycle extrapolates from the newest /clock by
the monotonic time since it arrived, at most ``sim_clock_extrapolation``, never backwards
(:class:`LoopClock`). Without a sim none
of that runs.

    ros2 run mrr_arm_controller arm_controller --ros-args -r __ns:=/mrr
        --params-file <arm_modules.yaml> --params-file <wrist.yaml>
        --params-file <supervisor.yaml>  (one line; ./mrr bringup does it)
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import mrr_description
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mrr_joint_driver.driver_container import DriverContainer, assembly_modules, hosted_node_args
from mrr_joint_driver.exceptions import DriverError
from mrr_joint_driver.joint_driver_node import JointDriverNode
from mrr_ros_common.control_process import freeze_startup, set_switch_interval
from mrr_ros_common.executors import ignore_shutdown_race, quiet_shutdown
from mrr_ros_common.handoff import HandOff
from mrr_ros_common.inbox import LoopInbox
from mrr_ros_common.periodic import run_periodic
from mrr_ros_common.realtime import (
    SWITCH_INTERVAL,
    StallMonitor,
    describe_scheduling,
    make_realtime,
)
from mrr_supervisor.exceptions import SupervisorError
from mrr_supervisor.supervisor_node import EndpointPort, SupervisorNode
from mrr_wrist.exceptions import WristError
from mrr_wrist.wrist_node import MotorPort, WristNode
from rclpy.clock import ROSClock
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from rclpy.time_source import TimeSource

from mrr_arm_controller.in_process import InProcessClient, InProcessCommand
from mrr_arm_controller.loop_stats import LoopStats, SectionStats
from mrr_msgs.srv import SetMode
from mrr_ros_common import DIAGNOSTICS_QOS
from mrr_ros_common import descriptor as _descriptor

#: The hosted nodes' ROS arguments never carry use_sim_time: the controller's clock drives them.
SIM_TIME_RULE = "use_sim_time:="


def without_sim_time(args: list[str]) -> list[str]:
    """``args`` without its ``-p use_sim_time:=...`` rules (see :class:`LoopClock`)."""
    out: list[str] = []
    index = 0
    while index < len(args):
        arg = args[index]
        rule = args[index + 1] if index + 1 < len(args) else ""
        # a rule for every node (use_sim_time:=) or for one (<node>:use_sim_time:=)
        sim_time = rule.startswith(SIM_TIME_RULE) or rule.split(":", 1)[-1].startswith(
            SIM_TIME_RULE
        )
        if arg in ("-p", "--param") and sim_time:
            index += 2
            continue
        out.append(arg)
        index += 1
    return out if out != ["--ros-args"] else []


class LoopClock:
    """Sim time for the hosted nodes, without a /clock round trip per cycle.

    Args:
        source: the controller node's clock (follows /clock when ``use_sim_time``).
        nodes: the hosted nodes, whose clocks are driven from :meth:`update`.
        max_extrapolation: how far past the newest /clock a cycle may extrapolate, s.
    """

    def __init__(self, source: Any, nodes: Sequence[Node], max_extrapolation: float) -> None:
        self.active = isinstance(source, ROSClock) and source.ros_time_is_active
        self._source = source
        self._clocks = [node.get_clock() for node in nodes]
        self._max_ns = int(max_extrapolation * 1e9)
        self._time_source = TimeSource()
        self._last_clock_ns = -1
        self._at_mono_ns = 0
        self._last_ns = 0
        if self.active:
            self._time_source.ros_time_is_active = True
            for clock in self._clocks:
                self._time_source.attach_clock(clock)

    def update(self) -> None:
        """Set every hosted clock to now (sim time); nothing without a sim."""
        if not self.active:
            return
        mono = time.monotonic_ns()
        clock_ns = self._source.now().nanoseconds
        if clock_ns != self._last_clock_ns:
            self._last_clock_ns = clock_ns
            self._at_mono_ns = mono
        now_ns = clock_ns + min(mono - self._at_mono_ns, self._max_ns)
        now_ns = max(now_ns, self._last_ns)
        if now_ns == self._last_ns:
            return
        self._last_ns = now_ns
        stamp = Time(nanoseconds=now_ns, clock_type=rclpy.clock.ClockType.ROS_TIME)
        for clock in self._clocks:
            clock.set_ros_time_override(stamp)


class ArmController:
    """The hosted nodes and the loop (see the module docstring).

    Args:
        node: the controller's own node (``/mrr/arm_controller``).
        modules: the CAN modules to drive.
        node_args: ROS arguments for the hosted nodes.
        assembly: the robot description, for every hosted node.
        wrist_motors: the DAUJ wrist's two motor nodes, J1 and J3 (``/mrr/wrist_m1``...), when
            the arm has the wrist: the wrist node is hosted too.
        with_supervisor: host the supervisor node.
        sim_clock_extrapolation: see :class:`LoopClock`, s.
    """

    def __init__(
        self,
        node: Node,
        modules: Sequence[str],
        node_args: list[str],
        *,
        assembly: str = mrr_description.DEFAULT_ASSEMBLY,
        wrist_motors: Sequence[str] = (),
        with_supervisor: bool = True,
        sim_clock_extrapolation: float = 0.05,
    ) -> None:
        self.node = node
        self.handoff = HandOff("publisher", on_error=self._on_publish_error)
        #: the hosted nodes' callbacks into the loop (the module docstring)
        self.inbox = LoopInbox(node.get_fully_qualified_name())
        # one robot description for every hosted node: the controller's (a node's own params
        # file section would otherwise win over a command-line assembly)
        overrides = [Parameter("assembly", value=assembly)]
        self.drivers = DriverContainer(
            node,
            modules,
            node_args,
            commands_in_cycle=False,
            parameter_overrides=overrides,
            inbox=self.inbox,
        )
        self._by_name: dict[str, JointDriverNode] = {}
        for driver in self.drivers.nodes:
            driver.deliver = self.handoff.post
            self._by_name[driver.get_fully_qualified_name()] = driver
        self.wrist: WristNode | None = None
        self.supervisor: SupervisorNode | None = None
        #: the wrist's two motor nodes and its own name, looked up once (not every cycle)
        self._wrist_motors: tuple[str, str] = ("", "")
        self._wrist_name = ""
        # the wrist and the supervisor run on the loop: its rate is theirs (the drivers')
        rate = 1.0 / self.drivers.period
        kwargs = {
            "context": node.context,
            "cli_args": node_args,
            "use_global_arguments": False,
            "inbox": self.inbox,
            "parameter_overrides": [*overrides, Parameter("control_rate", value=rate)],
        }
        try:
            if wrist_motors:
                self.wrist = self._make_wrist(kwargs, wrist_motors)
                self._wrist_name = self.wrist.get_fully_qualified_name()
            if with_supervisor:
                self.supervisor = SupervisorNode(
                    ports=self._endpoint_ports(), handoff=self.handoff, **kwargs
                )
        except (SupervisorError, WristError, KeyError):
            self._destroy_hosted()
            raise
        self.period = self.drivers.period
        self.realtime_priority = self.drivers.realtime_priority
        self.stats = LoopStats(self.period)
        self.sections = SectionStats(("read", "update", "write"))
        self.stall_monitor = StallMonitor()
        self.clock = LoopClock(node.get_clock(), self.hosted_nodes(), sim_clock_extrapolation)
        self.scheduling = "not started"
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="control", daemon=True)
        self._diag_pub = node.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        node.create_timer(1.0, self._publish_diagnostics)

    # ------------------------------------------------------------------ wiring
    def _driver(self, name: str) -> JointDriverNode:
        driver = self._by_name.get(name)
        if driver is None:
            raise KeyError(
                f"{name} is not a module of this arm controller (hosted: "
                f"{', '.join(self._by_name)})"
            )
        return driver

    def _make_wrist(self, kwargs: dict[str, Any], motor_names: Sequence[str]) -> WristNode:
        motors = (self._driver(motor_names[0]), self._driver(motor_names[1]))
        self._wrist_motors = (motor_names[0], motor_names[1])
        ports = [MotorPort(*self._driver_port(m)) for m in motors]
        wrist = WristNode(
            motor_ports=(ports[0], ports[1]),
            handoff=self.handoff,
            motor_msg=motors[0].state_msg,
            **kwargs,
        )
        configured = [str(n) for n in wrist.get_parameter("motor_nodes").value]
        if configured != list(motor_names):
            wrist.destroy_node()
            raise WristError(
                f"wrist motor_nodes {configured} are not the assembly's DAUJ motors "
                f"{list(motor_names)} driven by this arm controller"
            )
        return wrist

    @staticmethod
    def _driver_port(driver: JointDriverNode) -> tuple[InProcessCommand, InProcessClient]:
        name = driver.get_fully_qualified_name()
        return (
            InProcessCommand(driver.command_values),
            InProcessClient(SetMode, driver.on_set_mode, f"{name}/set_mode"),
        )

    def _endpoint_ports(self) -> dict[str, EndpointPort]:
        ports: dict[str, EndpointPort] = {}
        for name, driver in self._by_name.items():
            ports[name] = EndpointPort(*self._driver_port(driver))
        wrist = self.wrist
        if wrist is not None:
            name = wrist.get_fully_qualified_name()
            ports[name] = EndpointPort(
                InProcessCommand(wrist.command_values),
                InProcessClient(SetMode, wrist.on_set_mode, f"{name}/set_mode"),
            )
        return ports

    def hosted_nodes(self) -> list[Node]:
        """Every node this process hosts besides the controller's own."""
        nodes: list[Node] = list(self.drivers.nodes)
        if self.wrist is not None:
            nodes.append(self.wrist)
        if self.supervisor is not None:
            nodes.append(self.supervisor)
        return nodes

    # ------------------------------------------------------------------ the loop
    def start(self) -> None:
        """Open the bus and start the publisher and control threads."""
        self.handoff.start()
        self.drivers.link.start()
        self._thread.start()
        names = ", ".join(n.get_fully_qualified_name() for n in self.hosted_nodes())
        self.node.get_logger().info(
            f"arm controller at {1.0 / self.period:g} Hz, one loop for: {names}"
        )

    def _loop(self) -> None:
        problem = make_realtime(self.realtime_priority)
        if problem is not None:
            self.node.get_logger().warning(f"control thread: {problem}")
        self.scheduling = describe_scheduling()
        for driver in self.drivers.nodes:
            driver.scheduling = self.scheduling
        self.inbox.attach()
        try:
            run_periodic(self.period, self._guarded_cycle, self._stop, self.node.context.ok)
        finally:
            self.inbox.detach()

    def _guarded_cycle(self) -> None:
        with ignore_shutdown_race(self.node.context):
            self.cycle()

    def cycle(self) -> None:
        """One cycle: read, update, write (the module docstring), then hand off the states."""
        started = time.monotonic()
        self.clock.update()
        self.inbox.drain()  # services, the action, diagnostics: between two cycles
        drivers = self.drivers
        drivers.read()
        read = time.monotonic()
        # the modules' states as the cores hold them now: the wrist and the supervisor read
        # these snapshots (ModuleState's fields); the messages are made on the hand-off
        states = {}
        for name, driver in self._by_name.items():
            states[name] = driver.core.state()
        sensed = None
        wrist = self.wrist
        if wrist is not None:
            for index, motor in enumerate(self._wrist_motors):
                wrist.on_motor_state(index, states[motor])
            sensed = wrist.sense()
        supervisor = self.supervisor
        if supervisor is not None:
            endpoint_states: dict[str, Any] = dict(states)
            if sensed is not None:
                endpoint_states[self._wrist_name] = sensed.view
            supervisor.run_cycle(endpoint_states)
        if sensed is not None and wrist is not None:
            wrist.act(sensed)
        updated = time.monotonic()
        drivers.write(updated, publish_state=False)
        ended = time.monotonic()
        stamp = self._stamp()
        post = self.handoff.post
        for name, driver in self._by_name.items():
            snapshot = states[name]
            post(lambda d=driver, s=snapshot: d.publish_state(d.state_msg(s, stamp)))
        self.handoff.flush()
        self.stats.record(started, ended)
        self.sections.record(read - started, updated - read, ended - updated)
        report = self.stall_monitor.check(started, ended)
        if report:
            self.node.get_logger().warning(report)

    def _stamp(self) -> Any:
        """Now on the hosted nodes' clock (sim time with a sim), as a message stamp."""
        nodes = self.drivers.nodes
        return nodes[0].get_clock().now().to_msg()

    # ------------------------------------------------------------------ diagnostics
    def _on_publish_error(self, exc: BaseException) -> None:
        if self.node.context.ok():
            self.node.get_logger().error(f"publishing failed: {exc}", throttle_duration_sec=1.0)

    def _publish_diagnostics(self) -> None:
        figures = self.stats.figures()
        status = DiagnosticStatus()
        status.name = "mrr/arm_controller: control loop"
        status.hardware_id = "arm_controller"
        status.level = DiagnosticStatus.OK
        status.message = (
            f"{figures.rate_hz:.1f} Hz, {figures.late_cycles} late cycles, compute p50/p99 "
            f"{figures.compute_p50_ms:.3f}/{figures.compute_p99_ms:.3f} ms"
        )
        values = {str(k): str(v) for k, v in figures.as_dict().items()}
        values.update({k: str(v) for k, v in self.sections.as_dict().items()})
        values["scheduling"] = self.scheduling
        values["handoff_dropped"] = str(self.handoff.dropped)
        values["inbox_calls"] = str(self.inbox.handled)
        values["sim_time"] = str(self.clock.active)
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array = DiagnosticArray()
        array.header.stamp = self.node.get_clock().now().to_msg()
        array.status = [status]
        with ignore_shutdown_race(self.node.context):
            self._diag_pub.publish(array)

    # ------------------------------------------------------------------ shutdown
    def _destroy_hosted(self) -> None:
        for hosted in (self.supervisor, self.wrist):
            if hosted is not None:
                hosted.destroy_node()
        self.supervisor = None
        self.wrist = None

    def destroy(self) -> None:
        """Stop the loop, the publisher thread and the bus; destroy the hosted nodes."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        # shutdown is a safe state: every module holds before the bus closes
        self.drivers.send_shutdown_hold()
        self.handoff.stop()
        self._destroy_hosted()
        self.drivers.destroy()


def wrist_motor_nodes(assembly: str, namespace: str) -> list[str]:
    """The DAUJ wrist's motor nodes of ``assembly`` (J1 first), or [] when it has none."""
    arm = mrr_description.get_assembly(assembly)
    names = [m.name for m in arm.can_modules if m.module_type == "dauj_wrist"]
    return [f"{namespace.rstrip('/')}/{name}" for name in names]


def _spin_quietly(executor: SingleThreadedExecutor) -> None:
    with quiet_shutdown():
        executor.spin()


def main(args: list[str] | None = None) -> None:
    """Entry point ``arm_controller``."""
    argv = list(sys.argv if args is None else args)
    rclpy.init(args=argv)
    node = None
    controller = None
    executor: SingleThreadedExecutor | None = None
    clock_executor: SingleThreadedExecutor | None = None
    logger = rclpy.logging.get_logger("arm_controller")
    try:
        node = Node("arm_controller", namespace="/mrr")
        p = node.declare_parameter
        assembly = str(
            p(
                "assembly",
                mrr_description.DEFAULT_ASSEMBLY,
                _descriptor("robot description: its CAN modules and wrist", read_only=True),
            ).value
        )
        modules = [
            m
            for m in p(
                "modules",
                [""],
                _descriptor("modules to drive ([] or ['']: all the assembly's)", read_only=True),
            ).value
            if m
        ]
        with_supervisor = bool(
            p(
                "supervisor",
                True,
                _descriptor("host the door supervisor /mrr/supervisor", read_only=True),
            ).value
        )
        extrapolation = float(
            p(
                "sim_clock_extrapolation",
                0.05,
                _descriptor(
                    "with use_sim_time: how far past the newest /clock the loop extrapolates "
                    "on the monotonic clock, s (at least the sim's /clock period)",
                    read_only=True,
                    float_range=(0.0, 1.0),
                ),
            ).value
        )
        hosted = modules or assembly_modules(assembly)
        try:
            motors = wrist_motor_nodes(assembly, node.get_namespace())
        except mrr_description.DescriptionError as exc:
            raise DriverError(f"assembly '{assembly}': {exc}") from None
        controller = ArmController(
            node,
            hosted,
            without_sim_time(hosted_node_args(argv)),
            assembly=assembly,
            wrist_motors=motors,
            with_supervisor=with_supervisor,
            sim_clock_extrapolation=extrapolation,
        )
        # The controller's own node (its /clock subscription under use_sim_time, its
        # diagnostics) on an executor of its own: a /clock message then wakes a wait set of a
        # few entities, not the hosted nodes' services and parameters.
        clock_executor = SingleThreadedExecutor()
        clock_executor.add_node(node)
        clock_thread = threading.Thread(
            target=_spin_quietly, args=(clock_executor,), name="clock", daemon=True
        )
        executor = SingleThreadedExecutor()
        for hosted_node in controller.hosted_nodes():
            executor.add_node(hosted_node)
        # a thread that wakes on time gets the interpreter lock within 0.5 ms, not 5 ms; and
        # what start-up built stays out of the collector's full passes (control_process)
        set_switch_interval(SWITCH_INTERVAL)
        freeze_startup()
        controller.start()
        clock_thread.start()
        with quiet_shutdown():
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (DriverError, SupervisorError, WristError, KeyError) as exc:
        # a configuration error: explain it, no traceback
        logger.fatal(str(exc))
        raise SystemExit(2) from None
    finally:
        if clock_executor is not None:
            clock_executor.shutdown(timeout_sec=1.0)
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if controller is not None:
            controller.destroy()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
