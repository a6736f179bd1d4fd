"""``mrr mode <node> <mode>``: switch a joint module's (or the wrist's) working mode.

The equivalent of ``ros2 service call /mrr/<node>/set_mode mrr_msgs/srv/SetMode "{mode: 3}"``
for machines without ros2cli. The node may be given as ``shoulder``, ``/mrr/shoulder`` or
``mrr/shoulder``. The reply's message is printed; a refused switch exits 1.
"""

from __future__ import annotations

import argparse

from mrr_joint_driver.strategies import DRIVER_STRATEGIES, STRATEGY_HELP

MODES = {"off": 0, "position": 1, "torque": 2, "passive": 3}
#: The PASSIVE strategies offered: the driver's own list (mrr_joint_driver.strategies).
STRATEGIES = DRIVER_STRATEGIES


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``mode`` command."""
    parser = subparsers.add_parser(
        "mode",
        help="switch a module's working mode through its ~/set_mode service",
        description="Call /mrr/<node>/set_mode, e.g. `./mrr mode shoulder passive --strategy "
        "model`. PASSIVE strategies: "
        + "; ".join(f"{name}: {STRATEGY_HELP[name]}" for name in STRATEGIES)
        + ".",
    )
    parser.add_argument(
        "node", help="module or wrist node: shoulder, /mrr/shoulder or mrr/shoulder; wrist"
    )
    parser.add_argument("mode", choices=sorted(MODES, key=MODES.get))
    parser.add_argument(
        "--strategy",
        choices=STRATEGIES,
        default="",
        help="PASSIVE strategy (default: the driver's passive_strategy parameter)",
    )
    parser.add_argument("--trend", type=int, choices=(-1, 0, 1), default=0, help="motion trend")
    parser.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for a reply")
    parser.set_defaults(func=_mode)


def _mode(args: argparse.Namespace) -> int:
    from mrr_bringup.commands.module import report_reply
    from mrr_bringup.node_names import module_name
    from mrr_bringup.ros_client import CliNode
    from mrr_msgs.srv import SetMode

    module = module_name(args.node)
    request = SetMode.Request(
        mode=MODES[args.mode], passive_strategy=args.strategy, motion_trend=args.trend
    )
    with CliNode("mrr_mode") as cli:
        reply = cli.call_module(module, "set_mode", SetMode, request, args.timeout)
    return report_reply(module, reply)
