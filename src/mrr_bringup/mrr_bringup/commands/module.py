"""``mrr home|clear-fault|brake``: a module's request services from the command line.

Equivalents of ``ros2 service call /mrr/<node>/home std_srvs/srv/Trigger`` (and ``clear_fault``,
``set_brake`` with std_srvs/SetBool) for machines without ros2cli. ``home`` then follows the
module's ``~/state`` until homing ends (a progress line meanwhile), unless given ``--no-wait``.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass

from mrr_protocol.codec import STATUS_BITS, Mode

from mrr_bringup.exceptions import MrrError

# The one mode enum (ModuleState's numbers), so the pure part below needs no ROS.
MODE_POSITION = Mode.POSITION
MODE_HOMING = Mode.HOMING
MODE_FAULT = Mode.FAULT
STATUS_HOMED = STATUS_BITS["homed"]
#: Homing may take this long before ``home`` gives up waiting, s (about 25 s on the arm).
HOME_TIMEOUT = 120.0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``home``, ``clear-fault`` and ``brake`` commands."""
    node_help = "module: shoulder, /mrr/shoulder or mrr/shoulder"
    parser = subparsers.add_parser(
        "home",
        help="run a module's homing (moves to its homing switch) and wait until it ends",
        description="Call /mrr/<node>/home, then follow its state until homing ends; exit 1 "
        "when homing is refused or fails.",
    )
    parser.add_argument("node", help=node_help)
    parser.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for a reply")
    parser.add_argument("--no-wait", action="store_true", help="return once homing has started")
    parser.add_argument(
        "--home-timeout", type=float, default=HOME_TIMEOUT, help="seconds homing may take"
    )
    parser.set_defaults(func=_home)
    parser = subparsers.add_parser(
        "clear-fault", help="clear a module's latched fault (it returns to OFF)"
    )
    parser.add_argument("node", help=node_help)
    parser.add_argument("--timeout", type=float, default=5.0, help="seconds to wait")
    parser.set_defaults(func=_trigger, service="clear_fault")
    parser = subparsers.add_parser("brake", help="engage or release a module's brake")
    parser.add_argument("node", help=node_help)
    parser.add_argument("state", choices=("on", "off"))
    parser.add_argument("--timeout", type=float, default=5.0, help="seconds to wait")
    parser.set_defaults(func=_brake, service="set_brake")


def report_reply(node_name: str, reply) -> int:
    """Print a service reply's message (stderr when refused); the exit code."""
    print(f"{node_name}: {reply.message}", file=sys.stdout if reply.success else sys.stderr)
    return 0 if reply.success else 1


@dataclass(frozen=True)
class HomingOutcome:
    """How homing ended: ``ok`` and the text to print."""

    ok: bool
    text: str


def homing_outcome(
    mode: int, status: int, fault_message: str, seen_homing: bool, waited: float
) -> HomingOutcome | None:
    """Judge one state of a module after its ``~/home`` was accepted; None while homing runs.

    The driver reports MODE_HOMING from the accepted request until the module stops: in
    POSITION with STATUS_HOMED when it found its switch, in OFF or FAULT when it did not. A
    state from before the request took effect (no HOMING seen yet) is judged only after 2 s.
    """
    if mode == MODE_HOMING or (not seen_homing and waited < 2.0):
        return None
    if mode == MODE_POSITION and status & STATUS_HOMED:
        return HomingOutcome(True, "homed; holding position")
    if mode == MODE_FAULT:
        return HomingOutcome(False, f"homing failed: {fault_message or 'module fault'}")
    return HomingOutcome(False, f"homing ended without the homed flag (mode {mode})")


def _trigger(args: argparse.Namespace) -> int:
    from std_srvs.srv import Trigger

    from mrr_bringup.node_names import module_name
    from mrr_bringup.ros_client import CliNode

    module = module_name(args.node)
    with CliNode("mrr_module") as cli:
        reply = cli.call_module(module, args.service, Trigger, Trigger.Request(), args.timeout)
    return report_reply(module, reply)


def _brake(args: argparse.Namespace) -> int:
    from std_srvs.srv import SetBool

    from mrr_bringup.node_names import module_name
    from mrr_bringup.ros_client import CliNode

    module = module_name(args.node)
    request = SetBool.Request(data=args.state == "on")
    with CliNode("mrr_module") as cli:
        reply = cli.call_module(module, args.service, SetBool, request, args.timeout)
    return report_reply(module, reply)


def _home(args: argparse.Namespace) -> int:
    from rclpy.qos import qos_profile_sensor_data
    from std_srvs.srv import Trigger

    from mrr_bringup.node_names import module_name, node_path
    from mrr_bringup.ros_client import CliNode
    from mrr_msgs.msg import ModuleState

    module = module_name(args.node)
    with CliNode("mrr_home") as cli:
        latest: dict[str, object] = {}  # "state": the newest ModuleState
        cli.node.create_subscription(
            ModuleState,
            f"{node_path(module)}/state",
            lambda msg: latest.__setitem__("state", msg),
            qos_profile_sensor_data,
        )
        reply = cli.call_module(module, "home", Trigger, Trigger.Request(), args.timeout)
        if not reply.success or args.no_wait:
            return report_reply(module, reply)
        print(f"{module}: {reply.message}; waiting until it ends (Ctrl-C stops waiting)")
        outcome = _follow_homing(module, latest, args.home_timeout)
    if sys.stdout.isatty():
        print()
    print(f"{module}: {outcome.text}", file=sys.stdout if outcome.ok else sys.stderr)
    return 0 if outcome.ok else 1


def _follow_homing(module: str, latest: dict, timeout: float) -> HomingOutcome:
    """Follow the newest state the subscription stores until :func:`homing_outcome` decides."""
    tty = sys.stdout.isatty()
    start = last_line = time.monotonic()
    seen_homing = False
    while True:
        waited = time.monotonic() - start
        if waited > timeout:
            raise MrrError(f"homing of {module} did not end within {timeout:.0f} s")
        state = latest.get("state")
        if state is not None:
            seen_homing = seen_homing or state.mode == MODE_HOMING
            outcome = homing_outcome(
                state.mode, state.status, state.fault_message, seen_homing, waited
            )
            if outcome is not None:
                return outcome
            line = f"{module}: homing {waited:5.1f} s, position {state.position:+.3f} rad"
            if tty:
                print("\r" + line, end="", flush=True)
            elif time.monotonic() - last_line >= 5.0:
                print(line, flush=True)
                last_line = time.monotonic()
        time.sleep(0.1)
