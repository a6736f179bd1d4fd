"""``mrr env``: show the environment the other commands run in."""

from __future__ import annotations

import argparse
import os

_SHOWN = (
    "MRR_ROOT",
    "VIRTUAL_ENV",
    "ROS_DOMAIN_ID",
    "ROS_AUTOMATIC_DISCOVERY_RANGE",
    "RMW_IMPLEMENTATION",
    "AMENT_PREFIX_PATH",
)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``env`` command."""
    parser = subparsers.add_parser("env", help="print the environment settings in effect")
    parser.set_defaults(func=_env)


def _env(_args: argparse.Namespace) -> int:
    for name in _SHOWN:
        print(f"{name}={os.environ.get(name, '')}")
    return 0
