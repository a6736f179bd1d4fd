"""``mrr echo TOPIC``: print a topic's messages as YAML, like ``ros2 topic echo``.

The type comes from the graph (or ``--type``); the subscription's QoS is chosen to match every
publisher (best effort, or reliable and transient-local for a latched topic such as
``/robot_description``). Ctrl-C stops it.
"""

from __future__ import annotations

import argparse
import os
import queue
import sys
import time

from mrr_bringup.exceptions import MrrError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``echo`` command."""
    parser = subparsers.add_parser(
        "echo",
        help="print a topic's messages as YAML (like ros2 topic echo)",
        description="Print every message of TOPIC as YAML, separated by ---. `./mrr topics` "
        "lists the topics.",
    )
    parser.add_argument("topic", help="topic name, e.g. /mrr/supervisor/door_estimate")
    parser.add_argument("--type", default="", help="message type (default: from the graph)")
    parser.add_argument("--once", action="store_true", help="print one message and exit")
    parser.add_argument("-n", "--count", type=int, default=0, help="exit after N messages")
    parser.add_argument(
        "--timeout", type=float, default=5.0, help="seconds to wait for the topic to appear"
    )
    parser.set_defaults(func=_echo)


def topic_name(text: str) -> str:
    """``text`` as an absolute topic name (``mrr/shoulder/state`` -> ``/mrr/shoulder/state``)."""
    name = "/" + text.strip().strip("/")
    if name == "/" or "//" in name:
        raise MrrError(f"'{text}' is not a topic name")
    return name


def _echo(args: argparse.Namespace) -> int:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from mrr_bringup.ros_client import CliNode
    from mrr_bringup.topic_tools import import_type, message_yaml, subscription_qos

    topic = topic_name(args.topic)
    limit = 1 if args.once else max(0, args.count)
    with CliNode("mrr_echo") as cli:
        type_name = args.type or _wait_for_type(cli, topic, args.timeout)
        msg_type = import_type(type_name)
        infos = cli.node.get_publishers_info_by_topic(topic)
        choice = subscription_qos(
            (
                i.qos_profile.reliability == ReliabilityPolicy.RELIABLE,
                i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL,
            )
            for i in infos
        )
        qos = QoSProfile(
            depth=100,
            reliability=ReliabilityPolicy.RELIABLE
            if choice.reliable
            else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL
            if choice.transient_local
            else DurabilityPolicy.VOLATILE,
        )
        inbox: queue.Queue = queue.Queue()
        cli.node.create_subscription(msg_type, topic, inbox.put, qos)
        printed = 0
        try:
            while not limit or printed < limit:
                try:
                    msg = inbox.get(timeout=0.2)
                except queue.Empty:
                    continue
                print(message_yaml(msg), flush=True)
                printed += 1
        except KeyboardInterrupt:
            pass
        except BrokenPipeError:  # `./mrr echo ... | head`: the reader is gone, stop quietly
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


def _wait_for_type(cli, topic: str, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while True:
        types = dict(cli.node.get_topic_names_and_types())
        if topic in types:
            return types[topic][0]
        if time.monotonic() > deadline:
            raise MrrError(
                f"topic {topic} is not published (waited {timeout:.0f} s); "
                "`./mrr topics` lists the topics"
            )
        time.sleep(0.1)
