"""``mrr open-door``: send the ``/mrr/open_door`` goal and show its feedback live.

What ``make demo`` does for each of its runs, against a graph that is already up
(``./mrr bringup``): the knob pose the goal needs (it stands in for perception) comes from the
sim, as the demo's does: the door's ``door.knob_radius``/``door.knob_height`` parameters of
``/sim`` and the cart pose on ``/sim/cart_pose``; without a sim, give ``--knob-pose``. The
feedback (stage, estimated door angle, the commanded pull, the joint modes) is shown as it
comes; Ctrl-C cancels the goal. The exit code is 0 only when the task succeeded, and the
result's message is printed.
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from mrr_bringup.exceptions import MrrError

ACTION = "/mrr/open_door"
#: The action server unseen this long while a goal runs: it is gone (its process died), s.
SERVER_GONE_AFTER = 2.0
#: The OpenDoor goal's strategies (its STRATEGY_* constants; test_open_door_cli.py checks).
STRATEGIES = ("force", "multimode", "position", "adaptive")
#: Short names of the joint modes (ModuleState.MODE_*) for the feedback line.
MODE_SHORT = {0: "off", 1: "pos", 2: "trq", 3: "pas", 4: "hom", 5: "FLT"}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``open-door`` command."""
    parser = subparsers.add_parser(
        "open-door",
        help="send the open_door goal to a running graph and show its feedback (Ctrl-C cancels)",
        description="Send /mrr/open_door (mrr_msgs/action/OpenDoor) with the knob pose from the "
        "sim, show stage, door angle, pull and joint modes live; exit 0 only on success.",
    )
    parser.add_argument("--strategy", choices=STRATEGIES, default="force", help="task strategy")
    parser.add_argument(
        "--pull-force", type=float, default=30.0, help="most the gripper may pull with, N"
    )
    parser.add_argument("--target-deg", type=float, default=30.0, help="target door angle, deg")
    parser.add_argument(
        "--active-joint", default="", help="multimode: the one ACTIVE joint (default: shoulder)"
    )
    parser.add_argument(
        "--radius-estimate", type=float, default=0.0, help="position strategy: door radius, m"
    )
    parser.add_argument(
        "--knob-pose",
        type=float,
        nargs=7,
        metavar=("X", "Y", "Z", "QX", "QY", "QZ", "QW"),
        default=None,
        help="grasp pose of the tool at the knob in mrr_base (m, quaternion) instead of the sim's",
    )
    parser.add_argument(
        "--timeout", type=float, default=10.0, help="seconds to wait for the server and the sim"
    )
    parser.add_argument(
        "--result-timeout", type=float, default=300.0, help="seconds the task may take"
    )
    parser.set_defaults(func=_open_door)


# ------------------------------------------------------------------------------ pure part
def validate(args: argparse.Namespace) -> None:
    """Refuse goals the supervisor would refuse anyway, with the reason, before sending.

    Raises:
        MrrError: a non-positive pull force, a target outside (0, 90] deg, or a negative radius.
    """
    if not math.isfinite(args.pull_force) or args.pull_force <= 0.0:
        raise MrrError(f"--pull-force must be a positive force in N, not {args.pull_force}")
    if not 0.0 < args.target_deg <= 90.0:
        raise MrrError(f"--target-deg must be in (0, 90] deg, not {args.target_deg}")
    if args.radius_estimate < 0.0:
        raise MrrError(f"--radius-estimate must be >= 0 m, not {args.radius_estimate}")


def feedback_detail(pull_n: float, names: Sequence[str], modes: Sequence[int]) -> str:
    """The feedback line's detail: the commanded pull and each joint's mode."""
    joints = " ".join(
        f"{n}:{MODE_SHORT.get(int(m), str(m))}" for n, m in zip(names, modes, strict=False)
    )
    return f"pull {pull_n:5.1f} N  {joints}".rstrip()


def yaw_of(qx: float, qy: float, qz: float, qw: float) -> float:
    """Heading (rotation about z) of a quaternion, rad."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


# ------------------------------------------------------------------------------ ROS part
def _sim_knob_pose(cli, timeout: float) -> list[float]:
    """The knob's grasp pose in mrr_base from the sim's door parameters and cart pose."""
    import pinocchio as pin
    from geometry_msgs.msg import PoseStamped
    from mrr_sim.scenario import knob_pose_in_base
    from rcl_interfaces.srv import GetParameters
    from rclpy.qos import qos_profile_sensor_data

    client = cli.node.create_client(GetParameters, "/sim/get_parameters")
    if not client.wait_for_service(timeout_sec=timeout):
        raise MrrError(
            "no /sim in this domain to take the knob pose from (is `./mrr bringup` running?); "
            "on a real door give --knob-pose X Y Z QX QY QZ QW"
        )
    names = ["door.knob_radius", "door.knob_height"]
    reply = cli.call(client, GetParameters.Request(names=names), timeout)
    if len(reply.values) != len(names):
        raise MrrError("/sim does not have door.knob_radius and door.knob_height; give --knob-pose")
    radius, height = (float(v.double_value) for v in reply.values)
    # asked apart: a sim without the mirrored door answers an unknown name with no values
    side_reply = cli.call(client, GetParameters.Request(names=["door.hinge_side"]), timeout)
    mirrored = [v.string_value for v in side_reply.values] == ["right"]
    side = -1 if mirrored else 1
    poses: list[Any] = []
    cli.node.create_subscription(
        PoseStamped, "/sim/cart_pose", poses.append, qos_profile_sensor_data
    )
    deadline = time.monotonic() + timeout
    while not poses:
        if time.monotonic() > deadline:
            raise MrrError("no /sim/cart_pose within the timeout; is the sim running?")
        time.sleep(0.05)
    p, o = poses[-1].pose.position, poses[-1].pose.orientation
    knob = knob_pose_in_base((p.x, p.y, yaw_of(o.x, o.y, o.z, o.w)), radius, height, side)
    q = pin.Quaternion(knob[:3, :3]).coeffs()  # x, y, z, w
    return [*(float(v) for v in knob[:3, 3]), *(float(v) for v in q)]


class _Feedback:
    """The newest feedback, and every stage change, from the action client's callback."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.latest: Any = None
        self.stages: list[tuple[str, Any]] = []

    def __call__(self, message: Any) -> None:
        fb = message.feedback
        with self.lock:
            if not self.stages or self.stages[-1][0] != fb.stage:
                self.stages.append((fb.stage, fb))
            self.latest = fb


def _show(progress, fb: Any) -> None:
    detail = feedback_detail(-fb.applied_wrench.force.y, fb.joint_names, fb.joint_modes)
    progress.update(fb.stage, math.degrees(fb.door_angle), detail)


def _open_door(args: argparse.Namespace) -> int:
    validate(args)
    from rclpy.action import ActionClient

    from mrr_bringup.progress import DoorProgress
    from mrr_bringup.ros_client import CliNode
    from mrr_msgs.action import OpenDoor

    with CliNode("mrr_open_door") as cli:
        action = ActionClient(cli.node, OpenDoor, ACTION)
        if not action.wait_for_server(timeout_sec=args.timeout):
            raise MrrError(f"no {ACTION} action server (is `./mrr bringup` running?)")
        pose = args.knob_pose or _sim_knob_pose(cli, args.timeout)
        goal = OpenDoor.Goal(
            pull_force=float(args.pull_force),
            target_angle=math.radians(args.target_deg),
            strategy=args.strategy,
            active_joint=args.active_joint,
            radius_estimate=float(args.radius_estimate),
        )
        goal.knob_pose.header.frame_id = "mrr_base"
        position, orientation = goal.knob_pose.pose.position, goal.knob_pose.pose.orientation
        position.x, position.y, position.z = pose[:3]
        orientation.x, orientation.y, orientation.z, orientation.w = pose[3:]
        print(
            f"open-door: {args.strategy}, at most {args.pull_force:g} N, to {args.target_deg:g} "
            f"deg; knob at ({pose[0]:.3f}, {pose[1]:.3f}, {pose[2]:.3f}) m in mrr_base",
            flush=True,
        )
        feedback = _Feedback()
        sending = cli.in_executor(lambda: action.send_goal_async(goal, feedback_callback=feedback))
        handle = cli.wait_future(sending, args.timeout, "the goal's acceptance")
        if not handle.accepted:
            raise MrrError("the supervisor rejected the goal (another goal running?)")
        result_future = cli.wait_future(
            cli.in_executor(handle.get_result_async),
            args.timeout,
            "the result request",
            inner=False,
        )
        progress = DoorProgress(args.target_deg)
        try:
            result = _follow(
                result_future, feedback, progress, args.result_timeout, action.server_is_ready
            )
        except KeyboardInterrupt:
            progress.close()
            return _cancel(cli, handle, result_future)
        finally:
            progress.close()
    return _report(result)


def _follow(
    result_future,
    feedback: _Feedback,
    progress,
    timeout: float,
    server_is_ready: Callable[[], bool] = lambda: True,
) -> Any:
    shown = 0
    now = time.monotonic()
    deadline = now + timeout
    last_seen = now
    while not result_future.done():
        now = time.monotonic()
        if now > deadline:
            raise MrrError(f"no result within {timeout:.0f} s (the goal is still running)")
        if server_is_ready():
            last_seen = now
        elif now - last_seen > SERVER_GONE_AFTER:
            raise MrrError(
                f"the {ACTION} action server is gone mid-task: the supervisor's process "
                "stopped or died, so no result will come. Its modules hold, then brake, on "
                "their own watchdogs; `./mrr state --once` shows them"
            )
        with feedback.lock:
            changes, latest = feedback.stages[shown:], feedback.latest
            shown = len(feedback.stages)
        for _stage, fb in changes:
            _show(progress, fb)
        if latest is not None:
            _show(progress, latest)
        time.sleep(0.1)
    return result_future.result().result


def _report(result: Any) -> int:
    text = (
        f"open-door: {'succeeded' if result.success else 'FAILED'}: {result.message} "
        f"(door {math.degrees(result.angle_reached):.2f} deg estimated, {result.duration:.1f} s, "
        f"{result.control_rate_hz:.1f} Hz)"
    )
    print(text, file=sys.stdout if result.success else sys.stderr)
    if not result.success and result.failed_module:
        print(
            f"open-door: {result.failed_module} stopped the task; `./mrr state --once` shows it",
            file=sys.stderr,
        )
    return 0 if result.success else 1


def _cancel(cli, handle, result_future) -> int:
    print("\nopen-door: Ctrl-C, canceling the goal", file=sys.stderr, flush=True)
    cancel = cli.in_executor(handle.cancel_goal_async)
    deadline = time.monotonic() + 10.0
    while not result_future.done() and time.monotonic() < deadline:
        time.sleep(0.05)
    if result_future.done():
        result = result_future.result().result
        print(f"open-door: canceled: {result.message}", file=sys.stderr)
    elif not cancel.done():
        print("open-door: the supervisor did not answer the cancel request", file=sys.stderr)
    return 130
