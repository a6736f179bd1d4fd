"""``mrr record [-o DIR] [TOPIC ...|--all|--regex RE]``: record topics into an MCAP bag.

Runs the recorder node (``mrr_bringup recorder``, resolved through the ament index like
``ros2 run``) in place of this process, so Ctrl-C/SIGTERM reach it and the bag is finalised.
When the bag closes the recorder adds the link transforms to it (``add_frames``,
:mod:`mrr_bringup.bag_frames`), as ``mrr demo`` does for its bags; ``--no-frames`` leaves the
bag as recorded.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from mrr_bringup.exceptions import MrrError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``record`` command."""
    parser = subparsers.add_parser(
        "record",
        help="record topics into a rosbag2-compatible MCAP bag (like `ros2 bag record -s mcap`)",
        description="Record topics into a bag directory (metadata.yaml + .mcap files) that "
        "ros2 bag, Foxglove, PlotJuggler and rosbags read. Topics are re-resolved as they "
        "appear. Stop with Ctrl-C (or SIGTERM); the recorder's ~/start, ~/stop and ~/split "
        "services (std_srvs/Trigger) control it while it runs.",
    )
    parser.add_argument("topics", nargs="*", metavar="TOPIC", help="topic names to record")
    parser.add_argument("-o", "--output", type=Path, help="bag directory (must not exist)")
    parser.add_argument("-a", "--all", action="store_true", help="record every topic")
    parser.add_argument("-e", "--regex", default="", help="record topics matching this regex")
    parser.add_argument("-x", "--exclude-regex", default="", help="never record these topics")
    parser.add_argument("--include-hidden-topics", action="store_true")
    parser.add_argument(
        "-b", "--max-bag-size", type=int, default=0, help="split files at this size, bytes"
    )
    parser.add_argument(
        "-d", "--max-bag-duration", type=float, default=0.0, help="split files at this span, s"
    )
    parser.add_argument(
        "--compression", choices=["none", "lz4", "zstd"], default="none", help="chunk compression"
    )
    parser.add_argument(
        "--flush-period",
        type=float,
        default=1.0,
        help="write the open chunk at least this often, s (at most this much is lost on a kill)",
    )
    parser.add_argument(
        "--queue-depth",
        type=int,
        default=None,
        help="keep-last depth of each subscription, messages (default 2000: 0.4 s at "
        "5,000 msgs/s); what overflows it is counted and reported as lost",
    )
    parser.add_argument("--use-sim-time", action="store_true", help="stamp with /clock time")
    parser.add_argument(
        "--no-frames",
        action="store_true",
        help="do not add the link transforms (/mrr/tf, /mrr/tf_static as foxglove.FrameTransforms, "
        "computed from the recorded /joint_states, /sim/cart_pose, /sim/door and "
        "/robot_description) to the bag when it closes",
    )
    parser.set_defaults(func=_record)


def _yaml_list(items: list[str]) -> str:
    return "[" + ", ".join(f"'{t}'" for t in items) + "]"


def recorder_arguments(args: argparse.Namespace) -> list[str]:
    """The ``--ros-args`` of the recorder node for these command-line options."""
    if not (args.topics or args.all or args.regex):
        raise MrrError("nothing to record: give topic names, --regex or --all")
    for name in args.topics:
        if not name.startswith("/"):
            raise MrrError(f"topic '{name}' must be fully qualified (start with '/')")
        if "'" in name or "," in name:
            raise MrrError(f"'{name}' is not a valid topic name")
    ros = ["--ros-args"]

    def p(name: str, value: str) -> None:
        ros.extend(["-p", f"{name}:={value}"])

    if args.output is not None:
        if args.output.exists() and any(args.output.iterdir()):
            raise MrrError(f"output '{args.output}' exists and is not empty")
        p("output", str(args.output.resolve()))
    if args.topics:
        p("topics", _yaml_list(args.topics))
    if args.all:
        p("all", "true")
    if args.regex:
        p("regex", args.regex)
    if args.exclude_regex:
        p("exclude_regex", args.exclude_regex)
    if args.include_hidden_topics:
        p("include_hidden", "true")
    p("max_bag_size", str(args.max_bag_size))
    p("max_bag_duration", str(float(args.max_bag_duration)))
    p("compression", args.compression)
    p("flush_period", str(float(args.flush_period)))
    if args.queue_depth is not None:
        if args.queue_depth < 1:
            raise MrrError(f"--queue-depth must be at least 1, not {args.queue_depth}")
        p("queue_depth", str(args.queue_depth))
    if args.use_sim_time:
        p("use_sim_time", "true")
    if not getattr(args, "no_frames", False):
        p("add_frames", "true")
    return ros


def _record(args: argparse.Namespace) -> int:
    from mrr_ros_common.ament_run import resolve_executable

    ros_args = recorder_arguments(args)
    path = resolve_executable("mrr_bringup", "recorder")
    os.execv(path, [path, *ros_args])
    return 0  # not reached
