"""End to end: the ``sim`` node replaces ``module_sim``; six joint drivers hold the arm over CAN.

Real processes (resolved through the ament index like ``ros2 run``) on python-can udp_multicast
with hop_limit 0 and a port of this test's own; the ROS domain is the test's own (conftest).
The wrist motors act through the sim's documented identity mapping (wrist_m1 -> wrist_yaw,
wrist_m3 -> wrist_pitch).
"""

from __future__ import annotations

import os
import random
import time

import pytest
from mrr_ros_common.background import BackgroundNode
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from mrr_msgs.msg import ModuleState
from mrr_msgs.srv import SetMode

pytestmark = pytest.mark.graph

MODULES = ["waist", "shoulder", "elbow", "wrist_m1", "wrist_m3", "gripper_roll"]
HOLD_SECONDS = 10.0
TOLERANCE = 1e-3  # rad


class Observer(BackgroundNode):
    """Watches the drivers' states and the sim's joint truth, calls services."""

    def __init__(self) -> None:
        super().__init__("sim_graph_observer")
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.states: dict[str, list[ModuleState]] = {m: [] for m in MODULES}
        for module in MODULES:
            self.node.create_subscription(
                ModuleState, f"/mrr/{module}/state", self.states[module].append, qos
            )
        self.truth: list[JointState] = []
        self.node.create_subscription(JointState, "/sim/joint_states", self.truth.append, qos)

    def wait_for(self, what: str, condition, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return
            time.sleep(0.02)
        raise AssertionError(f"timed out waiting for {what}")


def _port() -> int:
    return 20000 + (os.getpid() * 53 + random.randrange(10000)) % 30000


def _enter_position(observer: Observer, module: str) -> None:
    observer.wait_for(
        f"{module} connected",
        lambda: (
            observer.states[module]
            and not observer.states[module][-1].status & ModuleState.STATUS_MODULE_LOST
        ),
    )
    message = ""
    for _ in range(3):
        if observer.states[module][-1].mode == ModuleState.MODE_FAULT:
            observer.call(Trigger, f"/mrr/{module}/clear_fault", Trigger.Request())
            time.sleep(0.2)
        response = observer.call(
            SetMode, f"/mrr/{module}/set_mode", SetMode.Request(mode=ModuleState.MODE_POSITION)
        )
        if response.success:
            observer.wait_for(
                f"{module} in POSITION",
                lambda: observer.states[module][-1].firmware_mode == ModuleState.MODE_POSITION,
            )
            return
        message = response.message
        time.sleep(0.3)
    raise AssertionError(f"{module}: cannot enter POSITION: {message}")


def test_six_drivers_hold_the_app_b_pose_through_the_sim(process_group):
    from mrr_sim.world import World

    world = World()  # the App. B pose the sim starts in, computed by the same code path
    initial = dict(world.placement.joints)
    world.close()

    port = _port()
    process_group.start(
        "mrr_sim",
        "sim",
        "--ros-args",
        "-p",
        f"can.port:={port}",
        "-p",
        "real_time_factor:=1.0",
        name="sim",
    )
    for module in MODULES:
        process_group.start(
            "mrr_joint_driver",
            "joint_driver",
            "--ros-args",
            "-r",
            "__ns:=/mrr",
            "-r",
            f"__node:={module}",
            "-p",
            f"can.port:={port}",
            # Seven Python processes share two cores here: a 100 Hz cycle and watchdogs of a
            # few cycles keep this a test of holding the pose, not of the host's scheduler.
            "-p",
            "control_rate:=100.0",
            "-p",
            "module_timeout:=0.25",
            "-p",
            "module_watchdog_timeout:=0.25",
            name=f"driver_{module}",
        )
    observer = Observer()
    try:
        for module in MODULES:
            _enter_position(observer, module)
        observer.wait_for("sim joint truth", lambda: len(observer.truth) > 0)
        time.sleep(0.5)  # brakes released, loops settled
        start = len(observer.truth)

        def stamp(message) -> float:
            return message.header.stamp.sec + message.header.stamp.nanosec * 1e-9

        # Hold for HOLD_SECONDS of sim time (the sim may run a little slower than the wall
        # clock on a loaded host; what is tested is the hold, not the pacing).
        observer.wait_for("a new ground-truth sample", lambda: len(observer.truth) > start)
        t0 = stamp(observer.truth[start])
        deadline = time.monotonic() + 4 * HOLD_SECONDS
        while stamp(observer.truth[-1]) - t0 < HOLD_SECONDS:
            assert time.monotonic() < deadline, "sim time stopped advancing"
            time.sleep(0.1)
        samples = observer.truth[start:]
        assert len(samples) > 50 * HOLD_SECONDS, "too few ground-truth samples"
        worst = {}
        for message in samples:
            for name, position in zip(message.name, message.position, strict=True):
                worst[name] = max(worst.get(name, 0.0), abs(position - initial[name]))
        assert set(worst) == set(initial)
        assert max(worst.values()) < TOLERANCE, worst
        for module in MODULES:
            last = observer.states[module][-1]
            assert last.mode == ModuleState.MODE_POSITION, (module, last.fault_message)
    finally:
        observer.close()
