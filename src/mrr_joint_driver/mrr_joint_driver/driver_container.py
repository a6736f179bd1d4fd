"""Several joint-driver nodes in one process: one CAN bus, read by one control thread.

Composition for small hosts. Every hosted module is still its own rclpy node ``/mrr/<module>``
(a :class:`~mrr_joint_driver.joint_driver_node.JointDriverNode`) with exactly the topics,
services, parameters and diagnostics of the standalone ``joint_driver``; what is shared:

- one python-can bus (:class:`~mrr_joint_driver.bus_link.BusLink`): on udp_multicast every socket
  receives and unpacks every frame on the bus, so six processes unpacked each frame six times;
- one dispatch per frame: its id is split once (:func:`split_frames`) and the frame goes to the
  node owning that node id; frames of other nodes are only counted (and their bus time measured
  once, in the shared :class:`~mrr_joint_driver.driver_core.BusMeter`);
- one control thread that steps every hosted driver at each deadline: 250 Hz costs one wake-up,
  not six;
- with ``use_sim_time``, each node's clock follows /clock as rclpy's does (the arm controller,
  :mod:`mrr_arm_controller`, is the graph's process: one loop for drivers, wrist and supervisor).

The container node itself (default name ``joint_drivers``) has two parameters: ``assembly``
(the robot description) and ``modules`` (default: every CAN module of the assembly). Each
hosted node reads its settings from the same params file the standalone drivers use (its
``/**:`` block, or a ``/mrr/<module>:`` block)::

    ros2 run mrr_joint_driver joint_driver_container --ros-args -r __ns:=/mrr
        -r __node:=joint_drivers --params-file config/arm_modules.yaml
        -p "modules:=[waist, shoulder, elbow]"  (one line; omit for the whole arm)
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import mrr_description
import rclpy
from mrr_model.modules import module_table
from mrr_protocol.exceptions import UnknownFrameId
from mrr_ros_common.control_process import freeze_startup, set_switch_interval
from mrr_ros_common.executors import quiet_shutdown
from mrr_ros_common.inbox import LoopInbox
from mrr_ros_common.realtime import (
    SWITCH_INTERVAL,
    StallMonitor,
    describe_scheduling,
    make_realtime,
    run_periodic,
)
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from mrr_joint_driver.bus_link import BusLink, Received
from mrr_joint_driver.driver_core import BusMeter
from mrr_joint_driver.exceptions import ConfigError, DriverError
from mrr_joint_driver.joint_driver_node import JointDriverNode
from mrr_protocol import codec

#: Remapping rules that name or place a node: the container's own, not its hosted nodes'.
_NODE_REMAPS = ("__node:=", "__name:=", "__ns:=")


def hosted_node_args(argv: Sequence[str]) -> list[str]:
    """The ROS arguments of ``argv`` that apply to the hosted driver nodes.

    Every ``--ros-args`` section is kept (params files, ``-p`` overrides, log levels, topic
    remaps) except the rules that rename or move a node (``__node``, ``__name``, ``__ns``,
    also in their node-targeted form ``name:__node:=x``): those name the container.

    Args:
        argv: the process's command line (without or with the program name).

    Returns:
        ``['--ros-args', ...]`` for ``rclpy.node.Node(cli_args=...)``, or ``[]``.
    """
    out: list[str] = []
    in_ros = False
    index = 0
    while index < len(argv):
        arg = argv[index]
        index += 1
        if arg == "--ros-args":
            in_ros = True
            continue
        if arg == "--":
            in_ros = False
            continue
        if not in_ros:
            continue
        if arg in ("-r", "--remap") and index < len(argv):
            rule = argv[index]
            index += 1
            target = rule.split(":", 1)[1] if rule.count(":=") and ":__" in rule else rule
            if target.startswith(_NODE_REMAPS):
                continue
            out += [arg, rule]
            continue
        out.append(arg)
    return ["--ros-args", *out] if out else []


def split_frames(
    frames: Sequence[Received], hosted: Sequence[int]
) -> tuple[dict[int, list[Received]], list[Received], list[Received]]:
    """Sort received frames by owner, splitting each id once.

    Args:
        frames: the frames received since the last cycle, oldest first.
        hosted: node ids of the hosted drivers.

    Returns:
        ``(own, broadcast, foreign)``: per hosted node id its frames; frames every hosted
        driver must see (error frames, extended or unknown ids, which each driver counts);
        valid frames of nodes not hosted here.
    """
    own: dict[int, list[Received]] = {node_id: [] for node_id in hosted}
    broadcast: list[Received] = []
    foreign: list[Received] = []
    for frame in frames:
        if frame.is_error_frame:
            broadcast.append(frame)
            continue
        try:
            _, node_id = codec.split_id(frame.arbitration_id, frame.is_extended_id)
        except UnknownFrameId:
            broadcast.append(frame)
            continue
        bucket = own.get(node_id)
        if bucket is None:
            foreign.append(frame)
        else:
            bucket.append(frame)
    return own, broadcast, foreign


class DriverContainer:
    """Hosts one :class:`JointDriverNode` per module on a shared bus and control thread.

    Args:
        container: the container's own node (its namespace is the drivers' namespace).
        modules: names of the modules to host (node names ``<namespace>/<module>``).
        node_args: ROS arguments for the hosted nodes (see :func:`hosted_node_args`).
        inbox: the queue through which the hosted nodes' callbacks reach their cores
            (:mod:`mrr_ros_common.inbox`); the container's own when None, or the hosting
            process's (the arm controller's), whose loop drains it.

    Raises:
        ConfigError: no modules, duplicate modules or node ids, or hosted modules that do not
            share one bus and one control rate.
    """

    def __init__(
        self,
        container: Node,
        modules: Sequence[str],
        node_args: list[str],
        *,
        commands_in_cycle: bool = True,
        parameter_overrides: list[Any] | None = None,
        inbox: LoopInbox | None = None,
    ) -> None:
        if not modules:
            raise ConfigError("modules", list(modules), "a non-empty list of module names")
        if len(set(modules)) != len(modules):
            raise ConfigError("modules", list(modules), "module names without duplicates")
        self.container = container
        self.inbox = LoopInbox(container.get_fully_qualified_name()) if inbox is None else inbox
        self.nodes: list[JointDriverNode] = []
        try:
            for module in modules:
                self.nodes.append(
                    JointDriverNode(
                        module,
                        send=self._send,
                        commands_in_cycle=commands_in_cycle,
                        inbox=self.inbox,
                        parameter_overrides=parameter_overrides or [],
                        context=container.context,
                        namespace=container.get_namespace(),
                        cli_args=node_args,
                        use_global_arguments=False,
                    )
                )
            first = self.nodes[0].settings
            for node in self.nodes[1:]:
                self._check_shared(first, node)
        except DriverError:
            self._destroy_nodes()
            raise
        self._by_id = {node.config.node_id: node for node in self.nodes}
        self.meter = BusMeter(first.config.bitrate)
        for node in self.nodes:
            node.core.bus_meter = self.meter
        self.period = first.config.period
        self.realtime_priority = max(node.settings.realtime_priority for node in self.nodes)
        self.link = BusLink(first.bus_kwargs, self._on_bus_error, on_reopen=self._on_reopen)
        self._stop = threading.Event()
        self._held_for_shutdown = False
        self._control = threading.Thread(target=self._control_loop, name="control", daemon=True)
        self.stall_monitor = StallMonitor()

    def _check_shared(self, first: Any, node: JointDriverNode) -> None:
        settings = node.settings
        module = settings.config.module
        if settings.bus_kwargs != first.bus_kwargs:
            raise ConfigError(
                f"{module}: can.*",
                settings.bus_kwargs,
                f"the bus of {first.config.module} ({first.bus_kwargs}): one container hosts "
                "the modules of one bus",
            )
        if settings.config.control_rate != first.config.control_rate:
            raise ConfigError(
                f"{module}: control_rate",
                settings.config.control_rate,
                f"{first.config.control_rate:g} Hz like {first.config.module}: one container "
                "runs one control rate",
            )
        if any(n.config.node_id == settings.config.node_id for n in self.nodes if n is not node):
            raise ConfigError(f"{module}: node_id", settings.config.node_id, "a unique node id")

    def start(self) -> None:
        """Open the bus and start the receive and control threads."""
        self.link.start()
        self._control.start()
        names = ", ".join(node.get_fully_qualified_name() for node in self.nodes)
        self.container.get_logger().info(
            f"hosting {len(self.nodes)} joint drivers on one bus at "
            f"{1.0 / self.period:g} Hz: {names}"
        )

    def _send(self, arbitration_id: int, data: bytes) -> bool:
        return self.link.send(arbitration_id, data)

    def _on_bus_error(self, message: str) -> None:
        for node in self.nodes:
            node.on_bus_error(message)

    def _on_reopen(self) -> None:
        for node in self.nodes:
            node.core.note_bus_reopened()

    def _control_loop(self) -> None:
        problem = make_realtime(self.realtime_priority)
        if problem is not None:
            self.container.get_logger().warning(f"control thread: {problem}")
        scheduling = describe_scheduling()
        for node in self.nodes:
            node.scheduling = scheduling
        self.inbox.attach()
        try:
            run_periodic(self.period, self.step, self._stop, self.container.context.ok)
        finally:
            self.inbox.detach()

    def step(self) -> None:
        """One cycle of every hosted driver, and the stall check (:class:`StallMonitor`)."""
        started = time.monotonic()
        self._step_drivers()
        report = self.stall_monitor.check(started, time.monotonic())
        if report:
            self.container.get_logger().warning(report)

    def _step_drivers(self) -> None:
        self.inbox.drain()
        for node in self.nodes:
            node.take_inputs()
        self.read()
        self.write(time.monotonic())

    def read(self) -> None:
        """Drain the bus and hand every hosted driver its frames (the cycle's first step)."""
        frames = self.link.drain()
        undecodable = self.link.take_undecodable()
        if undecodable:
            with self.inbox.guard():
                for node in self.nodes:
                    node.core.note_malformed(undecodable)
        own, broadcast, foreign = split_frames(frames, list(self._by_id))
        meter = self.meter
        for frame in foreign:
            meter.add(frame.timestamp, frame.arbitration_id, frame.data)
        valid = len(frames) - len(broadcast)
        for node_id, node in self._by_id.items():
            mine = own[node_id]
            # what a standalone driver counts as foreign: every valid frame of another node
            node.core.note_foreign_frames(valid - len(mine))
            node.read(mine + broadcast if broadcast else mine)

    def write(self, now: float, publish_state: bool = True) -> int:
        """Every hosted driver's frames of this cycle, sent in one burst (the last step).

        Returns how many frames went out.
        """
        burst = [frame for node in self.nodes for frame in node.write(now, publish_state)]
        send = self.link.send
        for arbitration_id, data in burst:
            send(arbitration_id, data)
        return len(burst)

    def send_shutdown_hold(self) -> int:
        """Command every module to hold (or OFF), once, before the bus closes.

        :meth:`DriverCore.shutdown_frames`; the loop must have stopped. Returns the frames sent.
        """
        if self._held_for_shutdown:
            return 0
        self._held_for_shutdown = True
        now = time.monotonic()
        per_module = [node.core.shutdown_frames(now) for node in self.nodes]
        frames = [frame for module_frames in per_module for frame in module_frames]
        for arbitration_id, data in frames:
            self.link.send(arbitration_id, data)
        held = sum(1 for module_frames in per_module if module_frames)
        if held:
            self.container.get_logger().info(
                f"commanded {held} modules to hold before exit; their watchdogs brake "
                "them after the hold time"
            )
        return len(frames)

    def _destroy_nodes(self) -> None:
        for node in self.nodes:
            node.destroy_node()
        self.nodes = []

    def destroy(self) -> None:
        """Stop the control thread, close the bus and destroy the hosted nodes."""
        self._stop.set()
        if self._control.is_alive():
            self._control.join(timeout=1.0)
        self.send_shutdown_hold()
        self.link.close()
        self._destroy_nodes()


def assembly_modules(assembly: str) -> list[str]:
    """The CAN modules of ``assembly``, base to tip.

    Raises:
        ConfigError: the assembly is unknown or malformed.
    """
    try:
        return list(module_table(assembly))
    except mrr_description.DescriptionError as exc:
        raise ConfigError("assembly", assembly, f"a known assembly ({exc})") from None


def main(args: list[str] | None = None) -> None:
    """Entry point ``joint_driver_container``."""
    argv = list(sys.argv if args is None else args)
    set_switch_interval(SWITCH_INTERVAL)
    rclpy.init(args=argv)
    container_node = None
    drivers = None
    executor: SingleThreadedExecutor | None = None
    try:
        container_node = Node("joint_drivers")
        executor = SingleThreadedExecutor()
        modules = container_node.declare_parameter(
            "modules",
            [""],
            ParameterDescriptor(
                type=ParameterType.PARAMETER_STRING_ARRAY,
                description="modules to host, one node <namespace>/<module> each",
                read_only=True,
            ),
        ).value
        assembly = container_node.declare_parameter(
            "assembly",
            mrr_description.DEFAULT_ASSEMBLY,
            ParameterDescriptor(
                description="robot description; with no `modules`, host all its CAN modules",
                read_only=True,
            ),
        ).value
        hosted = [m for m in modules if m] or assembly_modules(str(assembly))
        drivers = DriverContainer(container_node, hosted, hosted_node_args(argv))
        executor.add_node(container_node)
        for node in drivers.nodes:
            executor.add_node(node)
        drivers.start()
        # What is built so far lives as long as the process: keep it out of the cyclic
        # collector, whose full passes over it took ~14 ms (3.5 cycles at 250 Hz).
        freeze_startup()
        with quiet_shutdown():
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except DriverError as exc:
        # a configuration error: explain it, no traceback
        rclpy.logging.get_logger("joint_driver_container").fatal(str(exc))
        raise SystemExit(2) from None
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if drivers is not None:
            drivers.destroy()
        if container_node is not None:
            container_node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
