"""``mrr demo [-o DIR]``: the main job (``make demo``): open the door twice and report.

Brings the whole graph up headless (``config/graph.yaml``) for each run, opens the default
door (r = 0.8 m, M_f = 18 N·m) to 30 deg with the ``force`` strategy and then with
``multimode``, records a bag of each, and writes ``summary.json``, the report plots and a
snapshot PNG to ``results/demo/`` (``results/demo_<assembly>/`` for a graph given with
``--config``). Exits 0 only if the door reached the target both times.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demo`` command."""
    parser = subparsers.add_parser(
        "demo",
        help="bring up the graph headless, open the door (force, then multimode), report",
        description="Open the default door with the force and the multimode strategy, each in "
        "a fresh headless bring-up of the whole graph; write bags, summary.json, plots and a "
        "snapshot; exit 0 only if the door reached the target both times.",
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        help="output directory (default: results/demo, or results/demo_<assembly> with --config)",
    )
    parser.add_argument("--config", type=Path, default=None, help="graph YAML (default: installed)")
    parser.add_argument("--no-report", action="store_true", help="skip the plots")
    parser.set_defaults(func=_demo)


def _demo(args: argparse.Namespace) -> int:
    from mrr_bringup.demo import default_output, run_demo

    root = Path(os.environ.get("MRR_ROOT", "."))
    output = args.output or default_output(root, args.config)
    return run_demo(output, args.config, report=not args.no_report)
