"""The driver node in-process against module_sim's serve loop over a python-can virtual bus."""

from __future__ import annotations

import itertools
import threading
import time

import can
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from mrr_joint_driver.joint_driver_node import JointDriverNode
from mrr_sim.module_sim_node import ModuleSimulator, build_module
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import SetBool, Trigger

from mrr_msgs.msg import ModuleCommand, ModuleState
from mrr_msgs.srv import SetMode

_channels = itertools.count()


class Graph:
    def __init__(self):
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        channel = f"test_joint_driver_node_{next(_channels)}"
        self.sim_bus = can.Bus(interface="virtual", channel=channel)
        self.module = build_module("elbow", 3, "mrr2", seed=5)
        self.sim = ModuleSimulator(self.sim_bus, [self.module])
        self.sim_thread = threading.Thread(target=self.sim.run, daemon=True)
        self.sim_thread.start()
        self.driver = JointDriverNode(
            context=self.context,
            cli_args=["--ros-args", "-r", "__node:=elbow", "-r", "__ns:=/mrr"],
            parameter_overrides=[
                Parameter("can.interface", value="virtual"),
                Parameter("can.channel", value=channel),
                Parameter("control_rate", value=100.0),
                Parameter("module_timeout", value=0.1),
                # Firmware, driver and executor share one interpreter here: a GIL stall of a
                # few tens of ms must not trip the module-side watchdog (tested elsewhere).
                Parameter("module_watchdog_timeout", value=0.5),
            ],
        )
        self.client = rclpy.create_node("tester", context=self.context)
        self.states: list[ModuleState] = []
        self.diagnostics: list[DiagnosticArray] = []
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.client.create_subscription(ModuleState, "/mrr/elbow/state", self.states.append, qos)
        self.client.create_subscription(
            DiagnosticArray, "/diagnostics", self.diagnostics.append, 10
        )
        self.command_pub = self.client.create_publisher(ModuleCommand, "/mrr/elbow/command", 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.driver)
        self.executor.add_node(self.client)
        self.stopping = False
        self.spin_thread = threading.Thread(target=self._spin, daemon=True)
        self.spin_thread.start()

    def _spin(self):
        while self.context.ok() and not self.stopping:
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except (rclpy.executors.ExternalShutdownException, rclpy.executors.ShutdownException):
                return

    def call(self, srv_type, name, request, timeout=5.0):
        client = self.client.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=timeout), name
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert future.done(), f"{name} did not answer"
        return future.result()

    def wait_for(self, predicate, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.states and predicate(self.states[-1]):
                return self.states[-1]
            time.sleep(0.01)
        raise AssertionError(f"condition not met; last state {self.states[-1:]}")

    def close(self):
        self.sim.running = False
        self.sim_thread.join(timeout=2.0)
        self.stopping = True
        self.spin_thread.join(timeout=2.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.driver.destroy_node()
        self.client.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.sim_bus.shutdown()


@pytest.fixture
def graph():
    g = Graph()
    try:
        yield g
    finally:
        g.close()


def test_state_topic_services_and_commands(graph):
    state = graph.wait_for(lambda s: not s.status & ModuleState.STATUS_MODULE_LOST)
    assert state.module == "elbow"
    assert state.mode == ModuleState.MODE_OFF
    assert state.header.stamp.sec > 0
    count = len(graph.states)
    time.sleep(0.5)
    assert 25 <= len(graph.states) - count <= 60  # ~100 Hz, best effort

    response = graph.call(SetMode, "/mrr/elbow/set_mode", SetMode.Request(mode=9))
    assert not response.success and "unknown mode 9" in response.message
    response = graph.call(
        SetMode, "/mrr/elbow/set_mode", SetMode.Request(mode=ModuleState.MODE_POSITION)
    )
    assert response.success, response.message
    graph.wait_for(lambda s: s.firmware_mode == ModuleState.MODE_POSITION)

    response = graph.call(SetBool, "/mrr/elbow/set_brake", SetBool.Request(data=True))
    assert not response.success and "OFF" in response.message

    graph.command_pub.publish(ModuleCommand(setpoint=0.3))
    graph.wait_for(lambda s: abs(s.position - 0.3) < 5e-3, timeout=5.0)

    graph.command_pub.publish(ModuleCommand(setpoint=float("nan")))
    graph.command_pub.publish(ModuleCommand(setpoint=10.0))
    state = graph.wait_for(lambda s: s.status & ModuleState.STATUS_SETPOINT_CLAMPED)
    assert state.setpoint == pytest.approx(graph.driver.config.position_max)

    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline and not graph.diagnostics:
        time.sleep(0.05)
    values = {kv.key: kv.value for kv in graph.diagnostics[-1].status[0].values}
    assert graph.diagnostics[-1].status[0].name == "mrr/elbow: joint driver"
    for key in ("heartbeat_age_s", "bus_load", "dropped_frames", "malformed_frames", "bus_errors"):
        assert key in values
    assert float(values["bus_load"]) > 0.0


def test_home_and_clear_fault_services(graph):
    graph.wait_for(lambda s: not s.status & ModuleState.STATUS_MODULE_LOST)
    response = graph.call(Trigger, "/mrr/elbow/home", Trigger.Request())
    assert response.success, response.message
    graph.wait_for(lambda s: s.status & ModuleState.STATUS_HOMED, timeout=10.0)
    state = graph.wait_for(lambda s: s.mode == ModuleState.MODE_POSITION)
    assert abs(state.setpoint - state.position) < 0.01
    graph.module.firmware.inject_fault()
    state = graph.wait_for(lambda s: s.mode == ModuleState.MODE_FAULT)
    assert state.fault_code == ModuleState.FAULT_INJECTED
    response = graph.call(
        SetMode, "/mrr/elbow/set_mode", SetMode.Request(mode=ModuleState.MODE_TORQUE)
    )
    assert not response.success and "clear_fault" in response.message
    response = graph.call(Trigger, "/mrr/elbow/clear_fault", Trigger.Request())
    assert response.success, response.message
    graph.wait_for(lambda s: s.mode == ModuleState.MODE_OFF)


def test_a_fault_is_logged_once_at_error_and_diagnosed_at_once(graph, capfd):
    """Regression: the driver logged nothing when its module entered FAULT, and
    /diagnostics showed it only at the next 1 Hz tick."""
    graph.wait_for(lambda s: not s.status & ModuleState.STATUS_MODULE_LOST)
    response = graph.call(
        SetMode, "/mrr/elbow/set_mode", SetMode.Request(mode=ModuleState.MODE_POSITION)
    )
    assert response.success, response.message
    graph.wait_for(lambda s: s.firmware_mode == ModuleState.MODE_POSITION)
    time.sleep(1.2)  # past a 1 Hz diagnostics tick
    capfd.readouterr()
    delays = []
    for _ in range(3):
        before = len(graph.diagnostics)
        graph.module.firmware.inject_fault()
        faulted = time.monotonic()
        graph.wait_for(lambda s: s.mode == ModuleState.MODE_FAULT)
        while time.monotonic() - faulted < 1.5:
            errors = [
                array
                for array in graph.diagnostics[before:]
                if array.status and array.status[0].level == DiagnosticStatus.ERROR
            ]
            if errors:
                delays.append(time.monotonic() - faulted)
                break
            time.sleep(0.005)
        assert graph.call(Trigger, "/mrr/elbow/clear_fault", Trigger.Request()).success
        graph.wait_for(lambda s: s.mode == ModuleState.MODE_OFF)
        assert graph.call(
            SetMode, "/mrr/elbow/set_mode", SetMode.Request(mode=ModuleState.MODE_POSITION)
        ).success
        graph.wait_for(lambda s: s.firmware_mode == ModuleState.MODE_POSITION)
    logged = capfd.readouterr().err
    lines = [line for line in logged.splitlines() if "FAULT, code 9 (INJECTED)" in line]
    assert len(lines) == 3, logged  # once per fault
    assert all("[ERROR]" in line and "'elbow' (node 3)" in line for line in lines)
    # at once, not at the next 1 Hz tick (three faults: by chance all within 0.2 s of a tick
    # with probability 0.2 ** 3)
    assert len(delays) == 3 and max(delays) < 0.2, delays


def test_services_reach_the_core_on_the_control_thread_through_the_inbox(graph, monkeypatch):
    """~/set_mode from the executor is queued and run by the control loop at a cycle's top: the
    loop never shares the core with another thread (mrr_ros_common.inbox)."""
    graph.wait_for(lambda s: not s.status & ModuleState.STATUS_MODULE_LOST)
    assert graph.driver.inbox.attached
    control = graph.driver._control
    assert control is not None
    ran_on: list[int] = []
    set_mode = graph.driver.core.set_mode

    def recording(*args):
        ran_on.append(threading.get_ident())
        return set_mode(*args)

    monkeypatch.setattr(graph.driver.core, "set_mode", recording)
    handled = graph.driver.inbox.handled
    response = graph.call(
        SetMode, "/mrr/elbow/set_mode", SetMode.Request(mode=ModuleState.MODE_POSITION)
    )
    assert response.success, response.message
    assert ran_on == [control.ident]
    assert graph.driver.inbox.handled > handled


def _stamped(setpoint, stamp):
    msg = ModuleCommand(setpoint=setpoint)
    msg.header.stamp = stamp.to_msg()
    return msg


def test_a_command_stamped_before_a_switch_is_dropped_counted_and_reported_once(graph, capfd):
    """The header stamp orders a ~/command against ~/set_mode on the node clock: one stamped
    before the switch (a torque streamed up to a switch to POSITION) is never taken as a
    position; one stamped after it is. An unstamped command is taken, and reported once."""
    graph.wait_for(lambda s: not s.status & ModuleState.STATUS_MODULE_LOST)
    before_switch = graph.client.get_clock().now()
    response = graph.call(
        SetMode, "/mrr/elbow/set_mode", SetMode.Request(mode=ModuleState.MODE_POSITION)
    )
    assert response.success, response.message
    state = graph.wait_for(lambda s: s.firmware_mode == ModuleState.MODE_POSITION)
    hold = state.setpoint
    capfd.readouterr()
    for _ in range(5):
        graph.command_pub.publish(_stamped(hold + 0.5, before_switch))
        time.sleep(0.03)
    counters = graph.driver.core.counters
    deadline = time.monotonic() + 2.0
    while counters.commands_stale_after_switch < 3 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert counters.commands_stale_after_switch >= 3
    time.sleep(0.1)
    assert graph.states[-1].setpoint == pytest.approx(hold)
    count = len(graph.diagnostics)
    deadline = time.monotonic() + 3.0
    while len(graph.diagnostics) == count and time.monotonic() < deadline:
        time.sleep(0.05)
    values = {kv.key: kv.value for kv in graph.diagnostics[-1].status[0].values}
    assert int(values["commands_stale_after_switch"]) >= 3

    target = hold + 0.2
    graph.command_pub.publish(_stamped(target, graph.client.get_clock().now()))
    graph.wait_for(lambda s: s.setpoint == pytest.approx(target))
    graph.command_pub.publish(ModuleCommand(setpoint=hold))  # unstamped: taken
    graph.wait_for(lambda s: s.setpoint == pytest.approx(hold))
    graph.command_pub.publish(ModuleCommand(setpoint=target))
    graph.wait_for(lambda s: s.setpoint == pytest.approx(target))
    assert counters.commands_unstamped == 2
    logged = capfd.readouterr().err
    stale = [line for line in logged.splitlines() if "not after the switch" in line]
    assert len(stale) == 1 and "[WARN]" in stale[0], logged  # once per switch
    unstamped = [line for line in logged.splitlines() if "zero header stamp" in line]
    assert len(unstamped) == 1 and "[WARN]" in unstamped[0], logged
