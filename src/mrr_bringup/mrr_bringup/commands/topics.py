"""``mrr topics``: every topic of the graph with its type, publishers and rate.

Like ``ros2 topic list -t`` with ``ros2 topic hz`` for each: every topic is heard for
``--window`` s (serialised messages only, nothing decoded). Hidden topics (a name token starting
with ``_``, such as an action's) are listed with ``--all``.
"""

from __future__ import annotations

import argparse
import time

from mrr_bringup.exceptions import MrrError

#: Discovery takes at least this long before the topic list counts as complete, s.
DISCOVERY_MIN = 1.0
#: ... and the list must not have changed for this long, s.
STABLE_FOR = 1.0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``topics`` command."""
    parser = subparsers.add_parser(
        "topics",
        help="list topics with their types and rates (like ros2 topic list -t and hz)",
        description="List the graph's topics with type, publisher count and measured rate.",
    )
    parser.add_argument("--window", type=float, default=1.5, help="seconds to measure rates")
    parser.add_argument("--no-rates", action="store_true", help="list only, do not measure")
    parser.add_argument("--all", action="store_true", help="include hidden topics")
    parser.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for discovery")
    parser.set_defaults(func=_topics)


def is_hidden(topic: str) -> bool:
    """True for a topic with a name token starting with ``_`` (``ros2 topic list`` hides it)."""
    return any(token.startswith("_") for token in topic.split("/"))


def _discover(cli, timeout: float, hidden: bool) -> dict[str, str]:
    """Topic -> type, once another node is known and the list has not changed for 1 s.

    Our own node's topics are there at once; the graph's come as DDS discovers its processes,
    one after another and slower on a loaded host, so an unchanged list means little until
    some other node has appeared. After ``timeout`` s, whatever is known.
    """
    start = time.monotonic()
    deadline = start + timeout
    seen: dict[str, str] = {}
    stable_since = start
    own = cli.node.get_fully_qualified_name()
    while time.monotonic() < deadline:
        now = {
            name: types[0]
            for name, types in cli.node.get_topic_names_and_types()
            if hidden or not is_hidden(name)
        }
        others = [f"{ns.rstrip('/')}/{n}" for n, ns in cli.node.get_node_names_and_namespaces()]
        if now != seen:
            seen, stable_since = now, time.monotonic()
        elif (
            any(o != own for o in others)
            and time.monotonic() - start > DISCOVERY_MIN
            and time.monotonic() - stable_since > STABLE_FOR
        ):
            break
        time.sleep(0.1)
    return seen


def _topics(args: argparse.Namespace) -> int:
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from mrr_bringup.ros_client import CliNode
    from mrr_bringup.topic_tools import (
        RateEstimator,
        UnknownType,
        format_columns,
        format_rate,
        import_type,
    )

    with CliNode("mrr_topics") as cli:
        topics = _discover(cli, args.timeout, args.all)
        if not topics:
            raise MrrError("no topics found (is `./mrr bringup` running in this domain?)")
        rates: dict[str, RateEstimator] = {}
        if not args.no_rates:
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
            for name, type_name in topics.items():
                try:
                    msg_type = import_type(type_name)
                except UnknownType:
                    continue
                estimator = rates[name] = RateEstimator(window=args.window + 1.0)
                cli.node.create_subscription(
                    msg_type, name, lambda _raw, e=estimator: e.add(time.monotonic()), qos,
                    raw=True,
                )  # fmt: skip
            time.sleep(args.window)
        rows = []
        for name in sorted(topics):
            estimator = rates.get(name)
            rate = None if estimator is None else estimator.rate()
            rows.append(
                [
                    name,
                    topics[name],
                    str(cli.node.count_publishers(name)),
                    "-" if args.no_rates else format_rate(rate or None),
                ]
            )
    print(format_columns(["topic", "type", "pubs", "rate"], rows))
    return 0
