"""``mrr mode <node> <mode>``: switch a joint module's (or the wrist's) working mode.

The equivalent of ``ros2 service call /mrr/<node>/set_mode mrr_msgs/srv/SetMode "{mode: 3}"``
for machines without ros2cli. The reply's message is printed; a refused switch exits 1.
"""

from __future__ import annotations

import argparse

MODES = {"off": 0, "position": 1, "torque": 2, "passive": 3}
#: The drivers' PASSIVE strategies (mrr_joint_driver.driver_core.DRIVER_STRATEGIES); a driver
#: without the module torque loop refuses "torque_loop" and says why.
STRATEGIES = ("trend", "model", "torque_feedback", "torque_loop")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``mode`` command."""
    parser = subparsers.add_parser(
        "mode",
        help="switch a module's working mode through its ~/set_mode service",
        description="Call /mrr/<node>/set_mode, e.g. `mrr mode shoulder passive --strategy model`.",
    )
    parser.add_argument("node", help="module or wrist node name under /mrr, e.g. shoulder, wrist")
    parser.add_argument("mode", choices=sorted(MODES, key=MODES.get))
    parser.add_argument("--strategy", choices=STRATEGIES, default="", help="PASSIVE strategy")
    parser.add_argument("--trend", type=int, choices=(-1, 0, 1), default=0, help="motion trend")
    parser.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for a reply")
    parser.set_defaults(func=_mode)


def _mode(args: argparse.Namespace) -> int:
    from mrr_bringup.commands.module import call_service, report_reply
    from mrr_msgs.srv import SetMode

    request = SetMode.Request(
        mode=MODES[args.mode], passive_strategy=args.strategy, motion_trend=args.trend
    )
    return report_reply(
        args.node, call_service(args.node, "set_mode", SetMode, request, args.timeout)
    )
