"""``mrr bringup [--config FILE]``: start the whole node graph as separate processes."""

from __future__ import annotations

import argparse
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

from mrr_bringup.bringup import (
    Graph,
    can_port_for_domain,
    domain_id,
    load_graph,
    with_assembly,
    with_can_port,
)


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
    parser.add_argument(
        "--assembly",
        default=None,
        help="run the graph on this arm (an assembly name or YAML file; see `mrr urdf --list`)",
    )
    parser.add_argument("--log-dir", type=Path, default=None, help="also write one log per process")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many s")
    parser.add_argument(
        "--can-port",
        type=int,
        default=None,
        help="UDP port of the emulated CAN bus (default: 48000 + ROS_DOMAIN_ID, so two "
        "bring-ups in two domains do not share a bus)",
    )
    parser.add_argument(
        "--view", action="store_true", help="also serve the graph to Foxglove (see `mrr view`)"
    )
    parser.add_argument("--port", type=int, default=8765, help="the view's WebSocket port")
    parser.set_defaults(func=_bringup)


def _bringup(args: argparse.Namespace) -> int:
    config = args.config or default_config()
    domain = domain_id()
    port = can_port_for_domain(domain) if args.can_port is None else args.can_port
    print(f"[bringup] ROS_DOMAIN_ID {domain}, emulated CAN bus on UDP port {port}", flush=True)
    specs = load_graph(config)
    if args.assembly:
        specs = with_assembly(specs, args.assembly)
        print(f"[bringup] assembly {args.assembly}", flush=True)
    specs = with_can_port(specs, port)
    if args.view:
        from mrr_bringup.commands.view import check_port, view_spec

        specs.append(view_spec(check_port(args.port)))
    graph = Graph(specs, log_dir=args.log_dir)
    result = graph.run(duration=args.duration)
    alive = [name for name, code in result.exit_codes.items() if code is None]
    codes = ", ".join(f"{name} {code}" for name, code in result.exit_codes.items())
    print(
        f"[bringup] {len(result.exit_codes) - len(alive)} of {len(result.exit_codes)} processes "
        f"stopped (exit codes: {codes})"
        + (f"; still running: {', '.join(alive)}" if alive else ""),
        flush=True,
    )
    if result.first_to_exit is not None:
        return 1
    return 0
