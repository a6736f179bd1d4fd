"""``mrr bringup [--config FILE]``: start the whole node graph as separate processes."""

from __future__ import annotations

import argparse
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

from mrr_bringup.bringup import Graph, load_graph


def default_config() -> Path:
    """The installed default graph: sim, six joint drivers, wrist, supervisor, recorder."""
    return Path(get_package_share_directory("mrr_bringup")) / "config" / "graph.yaml"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``bringup`` command."""
    parser = subparsers.add_parser(
        "bringup",
        help="start the node graph from a YAML graph file (Ctrl-C stops it)",
        description="Start every process of a graph file, prefix their logs, stop all on Ctrl-C, "
        "and stop the rest when one exits.",
    )
    parser.add_argument(
        "--config", type=Path, default=None, help="graph YAML (default: the full arm)"
    )
    parser.add_argument("--log-dir", type=Path, default=None, help="also write one log per process")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many s")
    parser.add_argument(
        "--view", action="store_true", help="also serve the graph to Foxglove (see `mrr view`)"
    )
    parser.add_argument("--port", type=int, default=8765, help="the view's WebSocket port")
    parser.set_defaults(func=_bringup)


def _bringup(args: argparse.Namespace) -> int:
    config = args.config or default_config()
    specs = load_graph(config)
    if args.view:
        from mrr_bringup.commands.view import check_port, view_spec

        specs.append(view_spec(check_port(args.port)))
    graph = Graph(specs, log_dir=args.log_dir)
    result = graph.run(duration=args.duration)
    if result.first_to_exit is not None:
        return 1
    return 0
