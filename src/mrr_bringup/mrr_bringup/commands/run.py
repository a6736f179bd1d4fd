"""``mrr run <package> <executable> [args...]``: run a node by name, like ``ros2 run``."""

from __future__ import annotations

import argparse
import os

from mrr_ros_common.ament_run import resolve_executable


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` command."""
    parser = subparsers.add_parser(
        "run",
        help="run an executable of a package, resolved through the ament index like `ros2 run`",
        description="Run an executable of a package. Arguments after the executable are passed "
        "on unchanged, e.g. `--ros-args -p name:=value --params-file FILE`.",
    )
    parser.add_argument("package")
    parser.add_argument("executable")
    parser.add_argument("arguments", nargs=argparse.REMAINDER, help="passed to the executable")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    path = resolve_executable(args.package, args.executable)
    # Replace this process, so signals and the exit code are the node's own.
    os.execv(path, [path, *args.arguments])
    return 0  # not reached
