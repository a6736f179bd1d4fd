"""`mrr open-door` against a stand-in supervisor and sim.

The stand-ins run in this process: a node ``/sim`` with the door parameters and
``/sim/cart_pose``, and an ``/mrr/open_door`` action server that reports a few stages and then
succeeds, fails, or waits to be canceled. The full graph runs the same command in the README's
transcript; here what the command sends, shows and returns is checked exactly.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CART = (0.8, -0.4, 0.3)  # x, y, yaw of the cart in the sim's world


class StandIns:
    """/sim and /mrr/open_door in a context of their own, on a multi-threaded executor."""

    def __init__(self, outcome: str) -> None:
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from rclpy.action import ActionServer, CancelResponse
        from rclpy.callback_groups import ReentrantCallbackGroup
        from rclpy.executors import MultiThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data

        from mrr_msgs.action import OpenDoor

        # "<outcome>_mirrored": the sim has the mirrored door (door.hinge_side right); without
        # it the sim is one from before the mirrored door, which has no door.hinge_side
        self.mirrored = outcome.endswith("_mirrored")
        self.outcome = outcome.removesuffix("_mirrored")
        self.goals: list = []
        self.canceled = threading.Event()
        self.running = threading.Event()
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.sim = rclpy.create_node("sim", context=self.context)
        self.sim.declare_parameter("door.knob_radius", 0.9)
        self.sim.declare_parameter("door.knob_height", 1.05)
        if self.mirrored:
            self.sim.declare_parameter("door.hinge_side", "right")
        pose = PoseStamped()
        pose.header.frame_id = "world"
        pose.pose.position.x, pose.pose.position.y = CART[0], CART[1]
        pose.pose.orientation.z = math.sin(CART[2] / 2)
        pose.pose.orientation.w = math.cos(CART[2] / 2)
        pub = self.sim.create_publisher(PoseStamped, "/sim/cart_pose", qos_profile_sensor_data)
        self.sim.create_timer(0.05, lambda: pub.publish(pose))
        self.supervisor = rclpy.create_node("supervisor", namespace="/mrr", context=self.context)
        self.OpenDoor = OpenDoor
        self.server = ActionServer(
            self.supervisor, OpenDoor, "open_door", self._execute,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup(),
        )  # fmt: skip
        self.executor = MultiThreadedExecutor(num_threads=3, context=self.context)
        self.executor.add_node(self.sim)
        self.executor.add_node(self.supervisor)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _feedback(self, handle, stage: str, angle_deg: float, modes: list[int]) -> None:
        fb = self.OpenDoor.Feedback(stage=stage, door_angle=math.radians(angle_deg))
        fb.applied_wrench.force.y = -20.0
        fb.joint_names, fb.joint_modes = ["waist", "shoulder"], modes
        handle.publish_feedback(fb)

    def _execute(self, handle):
        self.goals.append(handle.request)
        result = self.OpenDoor.Result()
        for stage, angle, modes in [("approach", 0.0, [1, 1]), ("grasp", 0.0, [1, 1]),
                                    ("pull", 4.0, [3, 2]), ("pull", 8.0, [3, 2])]:  # fmt: skip
            self._feedback(handle, stage, angle, modes)
            time.sleep(0.3)
        self.running.set()
        if self.outcome == "vanish":  # the test destroys the server: no result ever comes
            while self.context.ok():
                time.sleep(0.1)
            return result
        if self.outcome == "cancel":
            deadline = time.monotonic() + 30
            while not handle.is_cancel_requested and time.monotonic() < deadline:
                self._feedback(handle, "pull", 8.0, [3, 2])
                time.sleep(0.1)
            if not handle.is_cancel_requested:  # fail the test, not the stand-in's executor
                handle.abort()
                result.message = "no cancel request within 30 s"
                return result
            self.canceled.set()
            handle.canceled()
            result.message = "canceled by the client"
            return result
        self._feedback(handle, "release", 10.0, [1, 1])
        time.sleep(0.3)
        result.angle_reached = math.radians(10.0)
        result.duration = 1.5
        if self.outcome == "succeed":
            handle.succeed()
            result.success, result.message = True, "door opened to 10.0 deg"
        else:
            handle.abort()
            result.message, result.failed_module = "module elbow faulted", "elbow"
        return result

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.sim.destroy_node()
        self.supervisor.destroy_node()
        import rclpy

        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def stand_ins(request):
    fake = StandIns(request.param)
    try:
        yield fake
    finally:
        fake.close()


def _open_door(*args: str) -> subprocess.Popen:
    # The command must start with Ctrl-C at its default, as from a terminal: a test runner
    # started in the background of a non-interactive shell ignores SIGINT, and children inherit
    # an ignored signal across exec (a handler is reset to the default instead).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return subprocess.Popen(
            [str(ROOT / "mrr"), "open-door", *args], stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, env=dict(os.environ, MRR_SKIP_SETUP="1"), cwd=ROOT,
        )  # fmt: skip
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize("stand_ins", ["succeed", "succeed_mirrored"], indirect=True)
def test_open_door_sends_the_goal_and_shows_the_feedback(stand_ins) -> None:
    from mrr_sim.scenario import knob_pose_in_base

    proc = _open_door(
        "--strategy", "multimode", "--pull-force", "20", "--target-deg", "10",
        "--active-joint", "elbow",
    )  # fmt: skip
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err
    (goal,) = stand_ins.goals
    assert (goal.strategy, goal.pull_force, goal.active_joint) == ("multimode", 20.0, "elbow")
    assert goal.target_angle == pytest.approx(math.radians(10.0))
    knob = knob_pose_in_base(CART, 0.9, 1.05, -1 if stand_ins.mirrored else 1)
    p = goal.knob_pose.pose.position
    assert (p.x, p.y, p.z) == pytest.approx(tuple(knob[:3, 3]))
    assert goal.knob_pose.header.frame_id == "mrr_base"
    stages = [ln.split("stage ")[1].split()[0] for ln in out.splitlines() if " stage " in ln]
    assert stages == ["approach", "grasp", "pull", "release"]
    assert "pull  20.0 N  waist:pas shoulder:trq" in out
    assert "open-door: succeeded: door opened to 10.0 deg" in out


@pytest.mark.parametrize("stand_ins", ["fail"], indirect=True)
def test_a_failed_task_exits_1_with_its_message(stand_ins) -> None:
    proc = _open_door("--target-deg", "10")
    _out, err = proc.communicate(timeout=90)
    assert proc.returncode == 1
    assert "open-door: FAILED: module elbow faulted" in err
    assert "elbow stopped the task; `./mrr state --once` shows it" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("stand_ins", ["cancel"], indirect=True)
def test_ctrl_c_cancels_the_goal(stand_ins) -> None:
    proc = _open_door()
    assert stand_ins.running.wait(timeout=60)
    proc.send_signal(signal.SIGINT)  # ./mrr execs python: this is the command itself
    _out, err = proc.communicate(timeout=30)
    assert stand_ins.canceled.is_set()
    assert proc.returncode == 130
    assert "canceling the goal" in err and "canceled: canceled by the client" in err
    assert "Traceback" not in err


def test_no_server_is_a_clear_error() -> None:
    proc = _open_door("--timeout", "1")
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert "no /mrr/open_door action server (is `./mrr bringup` running?)" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("stand_ins", ["vanish"], indirect=True)
def test_a_supervisor_gone_mid_task_is_a_clear_error(stand_ins) -> None:
    """Issue 22: when the supervisor's process dies mid-task no result comes; the command says
    the server is gone (within a few seconds) instead of waiting for its result timeout."""
    proc = _open_door()
    assert stand_ins.running.wait(timeout=60)
    stand_ins.server.destroy()  # as if its process died: the server leaves the graph
    started = time.monotonic()
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert "the /mrr/open_door action server is gone mid-task" in err
    assert "Traceback" not in err
    assert time.monotonic() - started < 20.0
