"""The supervisor node in-process against fake joint drivers, a fake wrist node and fake sim.

The fakes implement the drivers' ROS interface exactly (``~/state`` ModuleState / WristState,
``~/command``, ``~/set_mode``) with an ideal plant: POSITION jumps to the setpoint, TORQUE and
PASSIVE hold still and report the commanded torque as the measured one. That is enough to run
the approach and grasp for real and to check, in the pull, what the node sends against the force
law computed here independently (finite-difference Jacobian and potential-energy gradient).
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest
import rclpy
from geometry_msgs.msg import Twist, WrenchStamped
from mrr_supervisor.cart_motion import CartMotion
from mrr_supervisor.cycle_stats import CycleMonitor
from mrr_supervisor.endpoints import EndpointKind, build_endpoints
from mrr_supervisor.exceptions import ConfigError
from mrr_supervisor.model import ArmModel
from mrr_supervisor.supervisor_node import SupervisorNode, pose_matrix
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from mrr_msgs.action import OpenDoor
from mrr_msgs.msg import DoorState, ModuleCommand, ModuleState, WristCommand, WristState
from mrr_msgs.srv import SetMode

#: Start pose of the fake arm (rad): elbow up, gripper horizontal, within every limit.
Q0 = {
    "waist": 0.0,
    "shoulder": -1.1,
    "elbow": 0.8,
    "wrist_yaw": 0.0,
    "wrist_pitch": 0.3,
    "gripper_roll": 0.0,
}
BEST_EFFORT = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
RATE = 100.0  # Hz, fakes and supervisor (kept low: the test machine is shared)


class FakeJoint:
    """Ideal plant of one joint behind a fake driver."""

    def __init__(self, position: float) -> None:
        self.mode = ModuleState.MODE_OFF
        self.position = position
        self.setpoint = position
        self.feedforward = 0.0
        self.torque = 0.0
        self.fault_code = 0
        self.commands: list[tuple[float, float, int]] = []

    def command(self, setpoint: float, feedforward: float) -> None:
        self.commands.append((setpoint, feedforward, self.mode))
        self.setpoint, self.feedforward = setpoint, feedforward
        if self.mode == ModuleState.MODE_POSITION:
            self.position = setpoint
        elif self.mode == ModuleState.MODE_TORQUE:
            self.torque = setpoint + feedforward
        elif self.mode == ModuleState.MODE_PASSIVE:
            self.torque = feedforward

    def set_mode(self, mode: int) -> tuple[bool, str]:
        if self.fault_code:
            return False, "the module is in FAULT; call ~/clear_fault first"
        if mode == ModuleState.MODE_POSITION:
            self.setpoint = self.position
        self.mode = mode
        return True, f"-> {mode}"


class FakeDriver:
    """The ROS interface of one joint driver (``/mrr/<module>``) over a :class:`FakeJoint`."""

    def __init__(self, node: Node, module: str, joint: FakeJoint) -> None:
        self.module = module
        self.joint = joint
        self.publishing = True
        self.mode_calls: list[int] = []
        self.pub = node.create_publisher(ModuleState, f"/mrr/{module}/state", BEST_EFFORT)
        node.create_subscription(
            ModuleCommand, f"/mrr/{module}/command", self._on_command, BEST_EFFORT
        )
        node.create_service(SetMode, f"/mrr/{module}/set_mode", self._on_set_mode)

    def _on_command(self, msg: ModuleCommand) -> None:
        self.joint.command(msg.setpoint, msg.feedforward_torque)

    def _on_set_mode(self, req: SetMode.Request, res: SetMode.Response) -> SetMode.Response:
        self.mode_calls.append(req.mode)
        res.success, res.message = self.joint.set_mode(req.mode)
        return res

    def publish(self, stamp) -> None:
        if not self.publishing:
            return
        j = self.joint
        msg = ModuleState()
        msg.header.stamp = stamp
        msg.module = self.module
        msg.mode = ModuleState.MODE_FAULT if j.fault_code else j.mode
        msg.position = j.position
        msg.torque = j.torque
        msg.fault_code = j.fault_code
        msg.fault_message = "output torque above the module's limit" if j.fault_code else ""
        self.pub.publish(msg)


class FakeWrist:
    """The ROS interface of the wrist node (``/mrr/wrist``) over two :class:`FakeJoint`."""

    def __init__(self, node: Node, yaw: FakeJoint, pitch: FakeJoint) -> None:
        self.joints = (yaw, pitch)
        self.mode_calls: list[int] = []
        self.busy = False
        self.pub = node.create_publisher(WristState, "/mrr/wrist/state", BEST_EFFORT)
        node.create_subscription(
            WristCommand, "/mrr/wrist/command", self._on_command, QoSProfile(depth=10)
        )
        node.create_service(SetMode, "/mrr/wrist/set_mode", self._on_set_mode)

    def _on_command(self, msg: WristCommand) -> None:
        for k, j in enumerate(self.joints):
            j.command(msg.setpoint[k], msg.feedforward_torque[k])

    def _on_set_mode(self, req: SetMode.Request, res: SetMode.Response) -> SetMode.Response:
        # The real wrist node refuses a second change while one runs; a fake that answers at
        # once can only check that requests for its two joints come as one call.
        self.mode_calls.append(req.mode)
        for j in self.joints:
            res.success, res.message = j.set_mode(req.mode)
        return res

    def publish(self, stamp) -> None:
        msg = WristState()
        msg.header.stamp = stamp
        msg.joint_names = ["wrist_yaw", "wrist_pitch"]
        msg.mode = self.joints[0].mode
        msg.position = [j.position for j in self.joints]
        msg.torque = [j.torque for j in self.joints]
        self.pub.publish(msg)


class Harness:
    """Supervisor + fakes + an action client in one context, spun in a background thread."""

    def __init__(self, overrides: list[Parameter] | None = None) -> None:
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.fake = Node("fakes", context=self.context)
        self.joints = {name: FakeJoint(q) for name, q in Q0.items()}
        self.drivers = {
            m: FakeDriver(self.fake, m, self.joints[m])
            for m in ("waist", "shoulder", "elbow", "gripper_roll")
        }
        self.wrist = FakeWrist(self.fake, self.joints["wrist_yaw"], self.joints["wrist_pitch"])
        self.grasps = 0
        self.releases = 0
        self.fake.create_service(Trigger, "/sim/grasp", self._grasp)
        self.fake.create_service(Trigger, "/sim/release", self._release)
        self.cart: list[Twist] = []
        self.fake.create_subscription(Twist, "/sim/cart_velocity", self.cart.append, BEST_EFFORT)
        self.joint_states: list[JointState] = []
        self.fake.create_subscription(JointState, "/joint_states", self.joint_states.append, 10)
        self.wrenches: list[WrenchStamped] = []
        self.fake.create_subscription(
            WrenchStamped, "/mrr/supervisor/wrench_command", self.wrenches.append, 10
        )
        self.estimates: list[DoorState] = []
        self.fake.create_subscription(
            DoorState, "/mrr/supervisor/door_estimate", self.estimates.append, 10
        )
        self.fake.create_timer(1.0 / RATE, self._publish)
        params = [
            Parameter("control_rate", value=RATE),
            Parameter("task.pre_grasp_standoff", value=0.03),
            Parameter("task.approach_speed_fraction", value=1.0),
            Parameter("task.force_ramp_time", value=0.0),
            # Generous on a shared 2-core host; the stale-state test stops a publisher outright.
            Parameter("task.stale_timeout", value=1.5),
            # longer than the stale limit, so a silent module is reported as stale
            Parameter("task.mode_switch_timeout", value=4.0),
            # one periodic feedback per 10 s: what the client sees is what changed
            Parameter("feedback_rate", value=0.1),
            *(overrides or []),
        ]
        self.supervisor = SupervisorNode(context=self.context, parameter_overrides=params)
        self.client_node = Node("client", context=self.context)
        self.action = ActionClient(self.client_node, OpenDoor, "/mrr/open_door")
        self.feedback: list[OpenDoor.Feedback] = []
        # One thread, as the node's own main() spins it: the supervisor's state subscriptions
        # share a mutually exclusive group with its control timer, and a multi-threaded
        # executor can starve one of them behind the timer (ros2/rclcpp#2645 describes it).
        self.executor = SingleThreadedExecutor(context=self.context)
        for n in (self.fake, self.supervisor, self.client_node):
            self.executor.add_node(n)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _grasp(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self.grasps += 1
        res.success, res.message = True, "grasped"
        return res

    def _release(self, req: Trigger.Request, res: Trigger.Response) -> Trigger.Response:
        self.releases += 1
        res.success, res.message = True, "released"
        return res

    def _publish(self) -> None:
        stamp = self.fake.get_clock().now().to_msg()
        for d in self.drivers.values():
            d.publish(stamp)
        self.wrist.publish(stamp)

    def q(self) -> np.ndarray:
        return np.array([self.joints[n].position for n in self.supervisor.model.joint_names])

    def send(self, **fields) -> rclpy.task.Future:
        assert self.action.wait_for_server(timeout_sec=10.0)
        goal = OpenDoor.Goal()
        knob = fields.pop("knob", None)
        if knob is None:
            knob = self.supervisor.model.tool_pose(self.q())
        quat = pin.Quaternion(knob[:3, :3]).coeffs()  # x, y, z, w
        goal.knob_pose.header.frame_id = "mrr_base"
        p, o = goal.knob_pose.pose.position, goal.knob_pose.pose.orientation
        p.x, p.y, p.z = (float(v) for v in knob[:3, 3])
        o.x, o.y, o.z, o.w = (float(v) for v in quat)
        for key, value in fields.items():
            setattr(goal, key, value)
        future = self.action.send_goal_async(goal, feedback_callback=self._on_feedback)
        handle = wait_for(lambda: future.done() and future.result(), 10.0, "goal response")
        return handle

    def _on_feedback(self, msg) -> None:
        self.feedback.append(msg.feedback)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=5.0)
        for n in (self.fake, self.supervisor, self.client_node):
            n.destroy_node()
        rclpy.shutdown(context=self.context)


def wait_for(condition: Callable[[], object], timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.01)
    pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}")


def result_of(handle, timeout: float = 20.0):
    future = handle.get_result_async()
    return wait_for(lambda: future.done() and future.result(), timeout, "the action result")


def stage_is(h: Harness, stage: str) -> bool:
    return bool(h.feedback) and h.feedback[-1].stage == stage


@pytest.fixture
def harness():
    h = Harness()
    try:
        yield h
    finally:
        h.close()


# ------------------------------------------------------------------------ independent model
def fd_body_jacobian(model: ArmModel, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """J_b by central differences of the tool pose: column i = log(g^-1 g(q + eps e_i)) / eps."""
    g = pin.SE3(model.tool_pose(q))
    J = np.zeros((6, len(q)))
    for i in range(len(q)):
        dq = np.zeros(len(q))
        dq[i] = eps
        plus = pin.log6(g.actInv(pin.SE3(model.tool_pose(q + dq)))).vector
        minus = pin.log6(g.actInv(pin.SE3(model.tool_pose(q - dq)))).vector
        J[:, i] = (plus - minus) / (2 * eps)
    return J


def fd_gravity(model: ArmModel, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """g(q) = dV/dq by central differences of the potential energy."""
    out = np.zeros(len(q))
    for i in range(len(q)):
        dq = np.zeros(len(q))
        dq[i] = eps
        out[i] = (model.potential_energy(q + dq) - model.potential_energy(q - dq)) / (2 * eps)
    return out


# ------------------------------------------------------------------------ pure helpers
def test_endpoints_follow_the_description() -> None:
    modules = {
        "waist": ("waist",),
        "shoulder": ("shoulder",),
        "elbow": ("elbow",),
        "wrist_yaw": ("wrist_m1", "wrist_m3"),
        "wrist_pitch": ("wrist_m1", "wrist_m3"),
        "gripper_roll": ("gripper_roll",),
    }
    eps = build_endpoints(list(modules), modules)
    assert [e.node for e in eps] == [
        "/mrr/waist",
        "/mrr/shoulder",
        "/mrr/elbow",
        "/mrr/wrist",
        "/mrr/gripper_roll",
    ]
    wrist = eps[3]
    assert wrist.kind is EndpointKind.GROUP
    assert wrist.joints == ("wrist_yaw", "wrist_pitch")
    with pytest.raises(ConfigError, match="no CAN module"):
        build_endpoints(["waist", "tilt"], {"waist": ("waist",)})


def test_cart_motion_integrates_to_the_requested_move() -> None:
    motion = CartMotion(0.12, -0.05, math.radians(-8.0), 0.1, 0.2, start=3.0)
    x = y = yaw = 0.0
    dt = 1e-3
    t = 2.9
    while t < 3.0 + motion.duration + 0.2:
        v = motion.velocity(t)
        c, s = math.cos(yaw), math.sin(yaw)
        # the sim integrates base-axes velocities in the world exactly like this
        x += (c * v.vx - s * v.vy) * dt
        y += (s * v.vx + c * v.vy) * dt
        yaw += v.wz * dt
        t += dt
    assert x == pytest.approx(0.12, abs=2e-4)
    assert y == pytest.approx(-0.05, abs=2e-4)
    assert yaw == pytest.approx(math.radians(-8.0), abs=1e-3)
    assert motion.done(t) and motion.velocity(t).is_zero


def test_cycle_monitor_counts_late_cycles() -> None:
    m = CycleMonitor(0.004)
    times = [0.0, 0.004, 0.008, 0.020, 0.024]  # one gap of 3 periods
    for t in times:
        m.begin(t)
        m.record(0.001, 0.0005)
    s = m.summary()
    assert s.cycles == 5 and s.late_cycles == 1
    assert s.rate_hz == pytest.approx(4 / 0.024)
    assert s.latency_p50_ms == pytest.approx(1.0)


def test_pose_matrix_matches_pinocchio() -> None:
    rng = np.random.default_rng(4)
    for _ in range(5):
        R = pin.exp3(rng.normal(size=3))
        quat = pin.Quaternion(R).coeffs()
        g = pose_matrix((1.0, 2.0, 3.0), tuple(quat))
        np.testing.assert_allclose(g[:3, :3], R, atol=1e-12)
    with pytest.raises(ConfigError):
        pose_matrix((0, 0, 0), (0, 0, 0, 0))


# ------------------------------------------------------------------------ the node
def test_never_subscribes_under_sim_and_publishes_joint_states(harness: Harness) -> None:
    topics = {s.topic_name for s in harness.supervisor.subscriptions}
    assert topics and not any(t.startswith("/sim/") for t in topics)
    msg = wait_for(lambda: harness.joint_states and harness.joint_states[-1], 10, "joint states")
    assert list(msg.name) == list(harness.supervisor.model.joint_names)
    np.testing.assert_allclose(msg.position, [Q0[n] for n in msg.name], atol=1e-12)
    assert len(msg.effort) == 6


def test_force_pull_sends_the_force_law(harness: Harness) -> None:
    h = harness
    handle = h.send(strategy="force", pull_force=30.0)
    assert handle.accepted
    wait_for(lambda: stage_is(h, "pull") and h.wrenches, 20, "the pull stage")
    assert h.grasps == 1
    wait_for(
        lambda: all(j.mode == ModuleState.MODE_TORQUE for j in h.joints.values()),
        5,
        "all joints in TORQUE",
    )
    time.sleep(0.3)
    # Feedback comes at once on every stage and joint mode change, not only at its rate.
    torque = [ModuleState.MODE_TORQUE] * len(h.joints)
    wait_for(lambda: list(h.feedback[-1].joint_modes) == torque, 5, "feedback of the switch")
    stages = [f.stage for f in h.feedback]
    assert [s for k, s in enumerate(stages) if k == 0 or s != stages[k - 1]] == [
        "approach",
        "grasp",
        "pull",
    ]
    keys = [(f.stage, tuple(f.joint_modes)) for f in h.feedback]
    assert all(a != b for a, b in itertools.pairwise(keys))  # each one is news
    model = h.supervisor.model
    q = h.q()
    F = np.array([0.0, -30.0, 0.0, 0.0, 0.0, 0.0])  # pull toward the wrist, -y of tool
    expected = fd_body_jacobian(model, q).T @ F
    gravity = fd_gravity(model, q)
    for i, name in enumerate(model.joint_names):
        setpoint, feedforward, mode = h.joints[name].commands[-1]
        assert mode == ModuleState.MODE_TORQUE, name
        assert setpoint == pytest.approx(expected[i], abs=1e-4), name
        assert feedforward == pytest.approx(gravity[i], abs=1e-4), name
    w = h.wrenches[-1]
    assert w.header.frame_id == "tool"
    assert (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z) == pytest.approx((0, -30, 0))
    # The task's view of the door comes with each feedback, for recordings (the action's
    # feedback cannot be recorded): one estimate per feedback, the same angle, in tool.
    wait_for(lambda: len(h.estimates) >= len(h.feedback), 5, "a door estimate per feedback")
    assert [e.angle for e in h.estimates[: len(h.feedback)]] == pytest.approx(
        [f.door_angle for f in h.feedback], abs=1e-9
    )
    assert all(e.header.frame_id == "tool" for e in h.estimates)

    # Each feedback carries the time of the cycle it reports, on the supervisor's clock, so a
    # client places a stage change by it, not by when the feedback reached it.
    def seconds(stamp) -> float:
        return stamp.sec + stamp.nanosec * 1e-9

    fed = [seconds(f.stamp) for f in h.feedback]
    assert all(b > a for a, b in itertools.pairwise(fed))
    assert fed[0] > 0.0
    for f, e in zip(h.feedback, h.estimates, strict=False):
        assert seconds(f.stamp) == pytest.approx(seconds(e.header.stamp), abs=0.05)
    assert all(math.isfinite(e.knob_wrench.force.y) for e in h.estimates)
    # The wrist got one mode call per change for its two joints, never two.
    assert h.wrist.mode_calls == [ModuleState.MODE_POSITION, ModuleState.MODE_TORQUE]
    # No command was ever sent for a mode other than the one the module was in.
    for name, j in h.joints.items():
        assert all(m != ModuleState.MODE_OFF for _, _, m in j.commands), name
    cancel = handle.cancel_goal_async()
    wait_for(cancel.done, 5, "cancel response")
    result = result_of(handle)
    assert result.status == 5  # CANCELED
    assert not result.result.success
    assert "cancel" in result.result.message
    wait_for(
        lambda: all(j.mode == ModuleState.MODE_POSITION for j in h.joints.values()),
        5,
        "hold in POSITION after the cancel",
    )
    # Cycle statistics are reported (their values are measured by the benchmarks, not here).
    assert result.result.cycles > 0 and result.result.control_rate_hz > 0.0


def test_module_fault_aborts_and_names_the_module(harness: Harness) -> None:
    h = harness
    handle = h.send(strategy="multimode")
    wait_for(lambda: stage_is(h, "pull"), 20, "the pull stage")
    wait_for(
        lambda: (
            h.joints["shoulder"].mode == ModuleState.MODE_POSITION
            and h.joints["elbow"].mode == ModuleState.MODE_PASSIVE
        ),
        5,
        "multimode modes",
    )
    h.joints["shoulder"].fault_code = ModuleState.FAULT_OVER_TORQUE
    result = result_of(handle).result
    assert not result.success
    assert result.failed_module == "shoulder"
    assert "shoulder" in result.message and "over torque" in result.message
    # The others are brought back to POSITION to hold.
    wait_for(
        lambda: h.joints["elbow"].mode == ModuleState.MODE_POSITION, 5, "elbow holds in POSITION"
    )


def test_stale_state_aborts_and_names_the_module(harness: Harness) -> None:
    h = harness
    handle = h.send(strategy="force")
    wait_for(lambda: stage_is(h, "pull"), 20, "the pull stage")
    h.drivers["elbow"].publishing = False
    result = result_of(handle).result
    assert not result.success
    assert result.failed_module == "elbow"
    assert "stale" in result.message


def test_bad_goals_are_refused_with_a_reason(harness: Harness) -> None:
    h = harness
    result = result_of(h.send(strategy="teleport")).result
    assert not result.success and "unknown strategy 'teleport'" in result.message
    result = result_of(h.send(strategy="multimode", active_joint="wrist_pitch")).result
    assert not result.success and "wrist joint" in result.message
    result = result_of(h.send(strategy="position", radius_estimate=0.0)).result
    assert not result.success and "radius_estimate" in result.message
    far = np.eye(4)
    far[:3, 3] = [0.0, 3.0, 1.0]
    result = result_of(h.send(strategy="force", knob=far)).result
    assert not result.success and "out of reach" in result.message
