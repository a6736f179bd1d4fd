"""``mrr view [--port N]``: a Foxglove WebSocket server for a running graph (Ctrl-C stops it).

The server (:mod:`mrr_bringup.view_node`) binds to localhost only. Open it in the Foxglove app
with "Open connection" -> ``ws://localhost:8765`` and import ``doc/foxglove_layout.json``.
``mrr bringup --view`` starts the same server with the graph.
"""

from __future__ import annotations

import argparse

from mrr_bringup.bringup import Graph, ProcessSpec
from mrr_bringup.exceptions import MrrError

DEFAULT_PORT = 8765


def view_spec(port: int = DEFAULT_PORT, host: str = "127.0.0.1") -> ProcessSpec:
    """The view as one process of a graph."""
    return ProcessSpec(
        name="view",
        package="mrr_bringup",
        executable="view",
        parameters=(("port", int(port)), ("host", host)),
        nice=5,  # a viewer yields to the control processes
    )


def check_port(port: int) -> int:
    """Refuse a port outside 1..65535 (0 lets the system choose)."""
    if not 0 <= port <= 65535:
        raise MrrError(f"--port must be 0..65535, not {port}")
    return port


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``view`` command."""
    parser = subparsers.add_parser(
        "view",
        help="serve the running graph to Foxglove (WebSocket, localhost:8765)",
        description="Start a Foxglove WebSocket server bridging the running graph: joint "
        "states, link transforms (foxglove.FrameTransforms), the robot description, module "
        "states and modes, the wrench command as an arrow, the door, the knob force, the stage, "
        "diagnostics; set_mode services per module. Bound to 127.0.0.1 only.",
    )
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="WebSocket port")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many s")
    parser.set_defaults(func=_view)


def _view(args: argparse.Namespace) -> int:
    graph = Graph([view_spec(check_port(args.port))])
    print(f"[view] serving ws://localhost:{args.port} (Ctrl-C stops)", flush=True)
    result = graph.run(duration=args.duration)
    return 1 if result.first_to_exit is not None else 0
