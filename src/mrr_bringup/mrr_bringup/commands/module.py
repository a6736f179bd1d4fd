"""``mrr home|clear-fault|brake``: a module's request services from the command line.

Equivalents of ``ros2 service call /mrr/<node>/home std_srvs/srv/Trigger`` (and ``clear_fault``,
``set_brake`` with std_srvs/SetBool) for machines without ros2cli.
"""

from __future__ import annotations

import argparse
import sys

from mrr_bringup.exceptions import MrrError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``home``, ``clear-fault`` and ``brake`` commands."""
    for command, service, text in (
        ("home", "home", "run a module's homing (moves to its homing switch)"),
        ("clear-fault", "clear_fault", "clear a module's latched fault (it returns to OFF)"),
    ):
        parser = subparsers.add_parser(command, help=text)
        parser.add_argument("node", help="module name under /mrr, e.g. shoulder")
        parser.add_argument("--timeout", type=float, default=5.0, help="seconds to wait")
        parser.set_defaults(func=_trigger, service=service)
    parser = subparsers.add_parser("brake", help="engage or release a module's brake")
    parser.add_argument("node", help="module name under /mrr, e.g. shoulder")
    parser.add_argument("state", choices=("on", "off"))
    parser.add_argument("--timeout", type=float, default=5.0, help="seconds to wait")
    parser.set_defaults(func=_brake, service="set_brake")


def call_service(node_name: str, service: str, srv_type, request, timeout: float):
    """Call ``/mrr/<node>/<service>`` once; the reply, or MrrError naming what went wrong."""
    import rclpy

    name = f"/mrr/{node_name}/{service}"
    rclpy.init()
    node = rclpy.create_node("mrr_module_cli")
    try:
        client = node.create_client(srv_type, name)
        if not client.wait_for_service(timeout_sec=timeout):
            raise MrrError(f"service {name} is not available (is the driver running?)")
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
        if not future.done():
            raise MrrError(f"{name} did not answer within {timeout:.1f} s")
        return future.result()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def report_reply(node_name: str, reply) -> int:
    """Print a service reply's message (stderr when refused); the exit code."""
    print(f"{node_name}: {reply.message}", file=sys.stdout if reply.success else sys.stderr)
    return 0 if reply.success else 1


def _trigger(args: argparse.Namespace) -> int:
    from std_srvs.srv import Trigger

    reply = call_service(args.node, args.service, Trigger, Trigger.Request(), args.timeout)
    return report_reply(args.node, reply)


def _brake(args: argparse.Namespace) -> int:
    from std_srvs.srv import SetBool

    request = SetBool.Request(data=args.state == "on")
    return report_reply(
        args.node, call_service(args.node, args.service, SetBool, request, args.timeout)
    )
