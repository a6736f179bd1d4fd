"""The wrist node in-process against two fake motor drivers (own rclpy Context)."""

from __future__ import annotations

import math
import threading
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from mrr_wrist.wrist_node import WristNode
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.task import Future

from mrr_msgs.msg import ModuleCommand, ModuleState, WristCommand, WristState
from mrr_msgs.srv import SetMode
from mrr_wrist import dauj

PHI = dauj.DEFAULT_PHI


class FakeDriver:
    """A motor driver stand-in: publishes a ModuleState, records commands, serves set_mode."""

    def __init__(self, node, name: str, position: float) -> None:
        self.name = name
        self.position = position
        self.mode = ModuleState.MODE_POSITION
        self.refuse: str | None = None
        self.silent = False
        self.hang = False
        self.hung: list[Future] = []
        self.mode_requests: list[int] = []
        self.commands: list[ModuleCommand] = []
        self.pub = node.create_publisher(ModuleState, f"/mrr/{name}/state", 10)
        node.create_subscription(ModuleCommand, f"/mrr/{name}/command", self.commands.append, 10)
        node.create_service(
            SetMode,
            f"/mrr/{name}/set_mode",
            self.on_set_mode,
            callback_group=ReentrantCallbackGroup(),
        )

    async def on_set_mode(self, request, response):
        self.mode_requests.append(request.mode)
        if self.hang:
            self.hung.append(Future())
            await self.hung[-1]  # no answer until the test ends
        if self.refuse is not None:
            response.success, response.message = False, self.refuse
        else:
            self.mode = request.mode
            response.success, response.message = True, "ok"
        return response

    def publish(self) -> None:
        if self.silent:
            return
        msg = ModuleState()
        msg.module = self.name
        msg.mode = self.mode
        msg.position = self.position
        msg.setpoint = self.position
        last = self.commands[-1] if self.commands else None
        msg.torque_command = last.setpoint if last and self.mode == ModuleState.MODE_TORQUE else 0.0
        self.pub.publish(msg)


class Harness:
    def __init__(self, yaw: float, pitch: float) -> None:
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.wrist = WristNode(
            context=self.context,
            parameter_overrides=[Parameter("service_timeout", value=0.5)],
        )
        self.node = rclpy.create_node("fake_drivers", context=self.context)
        theta = dauj.inverse(*dauj.arm_joints_to_dauj(yaw, pitch), PHI)
        q1, q3 = dauj.motor_to_module_angles(*theta)
        self.m1 = FakeDriver(self.node, "wrist_m1", q1)
        self.m3 = FakeDriver(self.node, "wrist_m3", q3)
        self.states: list[WristState] = []
        self.node.create_subscription(WristState, "/mrr/wrist/state", self.states.append, 50)
        self.cmd_pub = self.node.create_publisher(WristCommand, "/mrr/wrist/command", 10)
        self.diagnostics: list[DiagnosticArray] = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 10)
        self.node.create_timer(0.01, self._tick)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.wrist)
        self.executor.add_node(self.node)
        self.stopping = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self.stopping and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def _tick(self) -> None:
        self.m1.publish()
        self.m3.publish()

    def wait_state(self, predicate, timeout: float = 10.0) -> WristState:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.states and predicate(self.states[-1]):
                return self.states[-1]
            time.sleep(0.01)
        raise AssertionError(f"wrist state condition not met; last {self.states[-1:]}")

    def set_mode(self, mode: int, strategy: str = "", timeout: float = 10.0):
        client = self.node.create_client(SetMode, "/mrr/wrist/set_mode")
        assert client.wait_for_service(timeout_sec=timeout)
        future = client.call_async(SetMode.Request(mode=mode, passive_strategy=strategy))
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert future.done(), "wrist set_mode did not answer"
        self.node.destroy_client(client)
        return future.result()

    def close(self) -> None:
        for future in (*self.m1.hung, *self.m3.hung):
            future.set_result(None)
        time.sleep(0.2)  # let the released service calls finish
        self.stopping = True
        self.thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=2.0)
        self.wrist.destroy_node()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def harness():
    made = []

    def make(yaw: float = 0.3, pitch: float = -0.2) -> Harness:
        h = Harness(yaw, pitch)
        made.append(h)
        return h

    yield make
    for h in made:
        h.close()


def test_state_reports_forward_kinematics(harness) -> None:
    h = harness(0.3, -0.2)
    state = h.wait_state(lambda s: s.mode == ModuleState.MODE_POSITION)
    assert list(state.joint_names) == ["wrist_yaw", "wrist_pitch"]
    assert state.position[0] == pytest.approx(0.3, abs=1e-9)
    assert state.position[1] == pytest.approx(-0.2, abs=1e-9)
    assert state.torque_reliable
    assert [m.module for m in state.motors] == ["wrist_m1", "wrist_m3"]


def test_torque_command_reaches_motors_through_4_28(harness) -> None:
    h = harness(0.3, -0.2)
    h.wait_state(lambda s: s.mode == ModuleState.MODE_POSITION)
    response = h.set_mode(ModuleState.MODE_TORQUE)
    assert response.success, response.message
    assert h.m1.mode == h.m3.mode == ModuleState.MODE_TORQUE
    h.wait_state(lambda s: s.mode == ModuleState.MODE_TORQUE)
    count = len(h.m1.commands)
    cmd = WristCommand()
    cmd.setpoint = [1.5, -0.75]
    deadline = time.monotonic() + 10.0
    while len(h.m1.commands) <= count + 3 and time.monotonic() < deadline:
        h.cmd_pub.publish(cmd)
        time.sleep(0.05)
    tau_pitch, tau_yaw = dauj.arm_joints_to_dauj(1.5, -0.75)
    theta = dauj.module_to_motor_angles(h.m1.position, h.m3.position)
    expected = dauj.motor_torques(*theta, tau_pitch, tau_yaw, PHI)
    assert h.m1.commands[-1].setpoint == pytest.approx(expected[0], abs=1e-9)
    assert h.m3.commands[-1].setpoint == pytest.approx(expected[1], abs=1e-9)
    # The fake reports the commanded torque as torque_command: the estimate closes the loop.
    state = h.wait_state(lambda s: abs(s.torque[0] - 1.5) < 1e-6)
    assert state.torque[1] == pytest.approx(-0.75, abs=1e-6)


def test_position_command_out_of_workspace_is_not_sent(harness) -> None:
    h = harness(0.1, 0.1)
    h.wait_state(lambda s: s.mode == ModuleState.MODE_POSITION)
    cmd = WristCommand()
    cmd.setpoint = [math.radians(40.0), 0.0]
    for _ in range(10):
        h.cmd_pub.publish(cmd)
        time.sleep(0.02)
    assert h.m1.commands == [] and h.m3.commands == []
    cmd.setpoint = [0.2, -0.1]
    deadline = time.monotonic() + 10.0
    while not h.m1.commands and time.monotonic() < deadline:
        h.cmd_pub.publish(cmd)
        time.sleep(0.05)
    target = dauj.forward(
        *dauj.module_to_motor_angles(h.m1.commands[-1].setpoint, h.m3.commands[-1].setpoint), PHI
    )
    assert dauj.dauj_to_arm_joints(*target) == pytest.approx((0.2, -0.1), abs=1e-9)


def test_mode_change_refused_by_one_motor_puts_the_other_back(harness) -> None:
    h = harness()
    h.wait_state(lambda s: s.mode == ModuleState.MODE_POSITION)
    h.m3.refuse = "module in FAULT, clear_fault first"
    response = h.set_mode(ModuleState.MODE_PASSIVE)
    assert not response.success
    assert "wrist_m3 refused: module in FAULT, clear_fault first" in response.message
    assert "wrist_m1 put back to POSITION" in response.message
    assert h.m1.mode_requests == [ModuleState.MODE_PASSIVE, ModuleState.MODE_POSITION]
    assert h.m1.mode == ModuleState.MODE_POSITION


def test_passive_uses_model_compensation_only(harness) -> None:
    h = harness()
    h.wait_state(lambda s: s.mode == ModuleState.MODE_POSITION)
    refused = h.set_mode(ModuleState.MODE_PASSIVE, "torque_feedback")
    assert not refused.success and "no joint torque sensor" in refused.message
    assert h.m1.mode_requests == []
    accepted = h.set_mode(ModuleState.MODE_PASSIVE)
    assert accepted.success, accepted.message
    state = h.wait_state(lambda s: s.mode == ModuleState.MODE_PASSIVE)
    assert state.passive_strategy == "model"


def test_silent_motor_faults_the_wrist_and_set_mode_fails(harness) -> None:
    h = harness()
    h.wait_state(lambda s: s.mode == ModuleState.MODE_POSITION)
    h.m1.silent = True
    state = h.wait_state(lambda s: s.fault_code == ModuleState.FAULT_MODULE_LOST)
    assert state.mode == ModuleState.MODE_FAULT
    assert "/mrr/wrist_m1" in state.fault_message
    response = h.set_mode(ModuleState.MODE_TORQUE)
    assert not response.success and "/mrr/wrist_m1" in response.message


def test_a_faulted_motor_makes_the_wrist_hold_the_other_where_it_is(harness) -> None:
    """A DAUJ wrist cannot be driven on one motor: when wrist_m3 faults in TORQUE, the wrist
    switches wrist_m1 to POSITION at once (before, it kept its last torque until its driver's
    command expiry); the torque command is void; once per fault."""
    h = harness()
    h.wait_state(lambda s: s.mode == ModuleState.MODE_POSITION)
    assert h.set_mode(ModuleState.MODE_TORQUE).success
    h.wait_state(lambda s: s.mode == ModuleState.MODE_TORQUE)
    before, asked_m3 = list(h.m1.mode_requests), list(h.m3.mode_requests)
    h.m3.mode = ModuleState.MODE_FAULT
    h.wait_state(lambda s: s.mode == ModuleState.MODE_FAULT)
    deadline = time.monotonic() + 5.0
    while h.m1.mode != ModuleState.MODE_POSITION and time.monotonic() < deadline:
        time.sleep(0.01)
    assert h.m1.mode == ModuleState.MODE_POSITION
    time.sleep(0.3)  # more FAULT cycles: asked once
    assert h.m1.mode_requests[len(before) :] == [ModuleState.MODE_POSITION]
    assert h.m3.mode_requests == asked_m3  # the faulted one: not asked


def test_unanswered_motor_times_out_without_blocking_the_node(harness) -> None:
    h = harness()
    h.wait_state(lambda s: s.mode == ModuleState.MODE_POSITION)
    h.m3.hang = True
    before = len(h.states)
    started = time.monotonic()
    response = h.set_mode(ModuleState.MODE_TORQUE)
    elapsed = time.monotonic() - started
    assert not response.success
    assert "wrist_m3 timeout: no answer from /mrr/wrist_m3/set_mode within 0.50 s" in (
        response.message
    )
    # wrist_m1 switched and is put back; wrist_m3 may have switched, so it is asked back too
    assert "wrist_m1 put back to POSITION" in response.message
    assert h.m1.mode_requests == [ModuleState.MODE_TORQUE, ModuleState.MODE_POSITION]
    assert h.m1.mode == ModuleState.MODE_POSITION
    assert elapsed < 5.0
    # The state kept flowing while the service waited: about 250 Hz for over 0.5 s.
    assert len(h.states) - before > 50


def test_diagnostics_report_the_wrist(harness) -> None:
    h = harness()
    h.wait_state(lambda s: s.mode == ModuleState.MODE_POSITION)
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        statuses = [st for arr in h.diagnostics for st in arr.status if "DAUJ wrist" in st.name]
        if statuses and {kv.key: kv.value for kv in statuses[-1].values}["mode"] != "unknown":
            break
        time.sleep(0.05)
    else:
        raise AssertionError("no wrist diagnostics")
    values = {kv.key: kv.value for kv in statuses[-1].values}
    assert values["mode"] == "POSITION"
    assert float(values["condition_number"]) >= 1.0
    assert "/mrr/wrist_m1_state_age_s" in values


def test_a_command_stamped_before_a_switch_is_dropped_not_taken_in_the_new_mode(harness) -> None:
    """A WristCommand sent for POSITION (rad) that arrives after the switch to TORQUE would be
    read as joint torques (N·m): stamped before the switch, it is dropped and counted. One
    stamped after the switch is taken; an unstamped one is taken as before."""
    h = harness(0.3, -0.2)
    h.wait_state(lambda s: s.mode == ModuleState.MODE_POSITION)
    before_switch = h.node.get_clock().now().to_msg()
    response = h.set_mode(ModuleState.MODE_TORQUE)
    assert response.success, response.message
    h.wait_state(lambda s: s.mode == ModuleState.MODE_TORQUE)
    count = len(h.m1.commands)
    stale = WristCommand()
    stale.header.stamp = before_switch
    stale.setpoint = [0.3, -0.2]
    for _ in range(5):
        h.cmd_pub.publish(stale)
        time.sleep(0.05)
    deadline = time.monotonic() + 5.0
    while h.wrist._counters["stale_after_switch"] < 5 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert h.wrist._counters["stale_after_switch"] == 5
    assert len(h.m1.commands) == count and len(h.m3.commands) == count  # nothing forwarded
    fresh = WristCommand()
    fresh.header.stamp = h.node.get_clock().now().to_msg()
    fresh.setpoint = [1.5, -0.75]
    deadline = time.monotonic() + 10.0
    while len(h.m1.commands) <= count and time.monotonic() < deadline:
        h.cmd_pub.publish(fresh)
        time.sleep(0.05)
    tau_pitch, tau_yaw = dauj.arm_joints_to_dauj(1.5, -0.75)
    theta = dauj.module_to_motor_angles(h.m1.position, h.m3.position)
    expected = dauj.motor_torques(*theta, tau_pitch, tau_yaw, PHI)
    assert h.m1.commands[-1].setpoint == pytest.approx(expected[0], abs=1e-9)
    unstamped = WristCommand()
    unstamped.setpoint = [0.5, 0.25]
    h.cmd_pub.publish(unstamped)
    deadline = time.monotonic() + 5.0
    while h.wrist._counters["unstamped"] == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert h.wrist._counters["unstamped"] == 1
    assert h.wrist._counters["stale_after_switch"] == 5
    before = len(h.diagnostics)
    deadline = time.monotonic() + 3.0
    while len(h.diagnostics) == before and time.monotonic() < deadline:
        time.sleep(0.05)
    values = {kv.key: kv.value for kv in h.diagnostics[-1].status[0].values}
    assert values["commands_stale_after_switch"] == "5"
    assert values["commands_unstamped"] == "1"
