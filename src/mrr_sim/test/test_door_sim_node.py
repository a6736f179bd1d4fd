"""The ``sim`` node (mrr_sim.sim_node): clock, ground truth and services, in its own Context."""

from __future__ import annotations

import itertools
import math
import sys
import threading
import time

import can
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from mrr_sim.sim_node import CLOCK_QOS, SWITCH_INTERVAL, TRUTH_QOS, SimNode
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from mrr_msgs.msg import DoorState
from mrr_msgs.srv import SetCartPose, Snapshot

_channels = itertools.count()


class Harness:
    def __init__(self) -> None:
        self.switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL)  # as the node's main() does
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.channel = f"mrr_sim_node_test_{next(_channels)}"
        self.sim = SimNode(
            context=self.context,
            parameter_overrides=[
                Parameter("can.interface", value="virtual"),
                Parameter("can.channel", value=self.channel),
                Parameter("real_time_factor", value=1.0),
            ],
        )
        self.client = rclpy.create_node("sim_test_client", context=self.context)
        self.clock: list[float] = []
        self.door: list[DoorState] = []
        self.cart: list[PoseStamped] = []
        self.client.create_subscription(
            Clock, "/clock", lambda m: self.clock.append(m.clock.sec + m.clock.nanosec * 1e-9),
            CLOCK_QOS,
        )  # fmt: skip
        self.client.create_subscription(DoorState, "/sim/door", self.door.append, TRUTH_QOS)
        self.client.create_subscription(PoseStamped, "/sim/cart_pose", self.cart.append, TRUTH_QOS)
        self.cart_cmd = self.client.create_publisher(Twist, "/sim/cart_velocity", TRUTH_QOS)
        self.executor = MultiThreadedExecutor(num_threads=3, context=self.context)
        self.executor.add_node(self.sim)
        self.executor.add_node(self.client)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()
        self.sim.start()

    def call(self, srv_type, name: str, request):
        client = self.client.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=5.0), f"{name} not offered"
        future = client.call_async(request)
        deadline = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert future.done(), f"{name} did not answer"
        return future.result()

    def wait_for(self, condition, timeout: float = 5.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            time.sleep(0.02)
        return False

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        # the spin thread must be out of the executor before its nodes' entities go
        self.thread.join(timeout=5.0)
        self.sim.destroy_node()
        self.client.destroy_node()
        rclpy.try_shutdown(context=self.context)
        sys.setswitchinterval(self.switch_interval)


@pytest.fixture(scope="module")
def harness():
    h = Harness()
    yield h
    h.close()


def test_clock_and_ground_truth_are_published(harness):
    assert harness.wait_for(lambda: len(harness.clock) > 50 and len(harness.door) > 5)
    assert all(b >= a for a, b in itertools.pairwise(harness.clock))
    door = harness.door[-1]
    assert door.header.frame_id == "tool"
    assert door.angle == pytest.approx(0.0, abs=1e-3)
    assert harness.wait_for(lambda: len(harness.cart) > 0)
    assert harness.cart[-1].pose.position.y == pytest.approx(0.8)


def test_paced_to_real_time(harness):
    # Behaviour, not speed: paced, the sim keeps advancing and never runs faster than the
    # pacer's catch-up pace (1.25x after a stall; free-running it does about 5x here). How
    # close to 1x it stays on a loaded host is measured by the benchmarks
    # (sim_real_time_factor.py, bench_graph.py), not asserted by a timed test.
    sim0, wall0 = harness.sim.world.time, time.monotonic()
    time.sleep(1.5)
    factor = (harness.sim.world.time - sim0) / (time.monotonic() - wall0)
    assert 0.5 < factor <= 1.25 + 0.01


def test_grasp_release_and_refusal(harness):
    response = harness.call(Trigger, "/sim/grasp", Trigger.Request())
    assert response.success, response.message
    assert harness.sim.world.grasped
    assert harness.call(Trigger, "/sim/release", Trigger.Request()).success
    moved = harness.call(
        SetCartPose, "/sim/set_cart_pose", SetCartPose.Request(x=1.1, y=0.8, yaw=math.pi / 2)
    )
    assert moved.success
    refused = harness.call(Trigger, "/sim/grasp", Trigger.Request())
    assert not refused.success
    assert "mm from the knob" in refused.message
    bad = harness.call(
        SetCartPose, "/sim/set_cart_pose", SetCartPose.Request(x=math.nan, y=0.0, yaw=0.0)
    )
    assert not bad.success and "finite" in bad.message


def test_reset_keeps_the_clock_monotonic(harness):
    before = harness.sim.world.time
    response = harness.call(Trigger, "/sim/reset", Trigger.Request())
    assert response.success
    assert harness.sim.world.time >= before
    # back at the App. B placement, up to the DAUJ transmission's sag (~1e-4 rad x 0.2 m)
    assert harness.sim.world.knob_distance() < 5e-5
    assert all(m.firmware.mode.name == "OFF" for m in harness.sim.sim.modules)


def test_cart_velocity_topic_drives_the_cart(harness):
    harness.call(Trigger, "/sim/reset", Trigger.Request())
    start = harness.sim.world.cart_pose()
    command = Twist()
    command.linear.y = -0.2  # backwards, away from the door
    harness.cart_cmd.publish(command)
    assert harness.wait_for(lambda: harness.sim.world.cart_pose().x > start.x + 0.05)
    harness.cart_cmd.publish(Twist())
    assert harness.wait_for(lambda: harness.sim.world.cart_velocity == (0.0, 0.0, 0.0))


def test_the_cart_stops_when_its_commands_stop(harness):
    # cart.command_timeout (0.5 s of sim time), as a mobile base's cmd_vel timeout: after one
    # command and then silence the cart moves for half a second and stops by itself.
    assert harness.wait_for(lambda: harness.cart_cmd.get_subscription_count() > 0)
    twist = Twist()
    twist.linear.y, twist.angular.z = -0.02, 0.1
    harness.cart_cmd.publish(twist)
    assert harness.wait_for(lambda: harness.sim.world.cart_velocity == (0.0, -0.02, 0.1))
    moving_since = harness.sim.world.time
    assert harness.wait_for(lambda: harness.sim.world.cart_velocity == (0.0, 0.0, 0.0), timeout=3.0)
    assert 0.4 <= harness.sim.world.time - moving_since <= 0.8
    assert harness.sim.cart_timeouts == 1


def test_snapshot_service_writes_a_png(harness, tmp_path):
    path = tmp_path / "scene.png"
    response = harness.call(
        Snapshot, "/sim/snapshot", Snapshot.Request(path=str(path), width=200, height=150)
    )
    assert response.success, response.message
    assert path.read_bytes().startswith(b"\x89PNG")
    bad = harness.call(Snapshot, "/sim/snapshot", Snapshot.Request(path="", width=0, height=0))
    assert not bad.success


def test_friction_moment_parameter_is_range_checked(harness):
    ok = harness.sim.set_parameters([Parameter("door.friction_moment", value=12.0)])
    assert ok[0].successful
    assert harness.sim.world.door.friction_moment == pytest.approx(12.0)
    refused = harness.sim.set_parameters([Parameter("door.friction_moment", value=45.0)])
    assert not refused[0].successful
    assert harness.sim.world.door.friction_moment == pytest.approx(12.0)


def test_waist_start_turns_the_initial_pose_and_keeps_the_gripper_facing_the_door():
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        sim = SimNode(
            context=context,
            parameter_overrides=[
                Parameter("can.interface", value="virtual"),
                Parameter("can.channel", value=f"mrr_sim_node_test_{next(_channels)}"),
                Parameter("arm.waist_start", value=0.3),
            ],
        )
        try:
            q = sim.world.joint_positions()
            assert q["waist"] == pytest.approx(0.3, abs=1e-6)
            assert q["wrist_yaw"] == pytest.approx(-0.3, abs=1e-3)
            _, R = sim.world.tool_pose()
            assert R[:, 1] @ [-1.0, 0.0, 0.0] > 0.999  # the gripper axis still points at it
        finally:
            sim.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_diagnostics_report_the_modules_sensor_to_actuation_age(harness):
    """COMMANDs to the waist that name its newest STATE: the sim's /diagnostics values carry
    the waist's age (a few ms) and the arm's histogram; modules never commanded report nan."""
    from mrr_protocol.codec import Frame, Mode
    from mrr_sim.module_firmware import histogram_figures, parse_histogram

    from mrr_protocol import codec

    waist = harness.sim.sim.modules[0]
    bus = can.Bus(interface="virtual", channel=harness.channel)
    try:
        newest = 0
        for sequence in range(100):
            while (message := bus.recv(timeout=0.0)) is not None:
                frame, node = codec.split_id(message.arbitration_id)
                if frame is Frame.STATUS and node == waist.firmware.node_id:
                    newest = codec.decode(message.arbitration_id, message.data).signals[
                        "state_sequence"
                    ]
            arbitration_id, data = codec.encode(
                Frame.COMMAND,
                waist.firmware.node_id,
                mode=int(Mode.OFF),
                sequence=sequence % codec.COMMAND_SEQUENCE_MODULO,
                state_reference=newest,
                feedforward_torque=0.0,
            )
            bus.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False))
            time.sleep(0.004)
    finally:
        bus.shutdown()
    values = harness.sim._age_values()
    p50 = float(values[f"{waist.name}.sensor_to_actuation_p50_ms"])
    assert 0.0 < p50 < 50.0
    assert float(values[f"{waist.name}.sensor_to_actuation_max_ms"]) >= p50
    others = [m.name for m in harness.sim.sim.modules[1:]]
    assert all(math.isnan(float(values[f"{name}.sensor_to_actuation_p50_ms"])) for name in others)
    counts = parse_histogram(values["sensor_to_actuation_histogram"])
    assert int(values["sensor_to_actuation_samples"]) == sum(counts.values()) >= 50
    binned = histogram_figures(counts, float(values["sensor_to_actuation_bin_ms"]) * 1e-3)
    assert binned["sensor_to_actuation_p50_ms"] == pytest.approx(
        float(values["sensor_to_actuation_p50_ms"]), abs=0.11
    )
