"""``mrr exec -- <command...>``: run any command inside the MRR environment."""

from __future__ import annotations

import argparse
import os
import shutil

from mrr_bringup.exceptions import MrrError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``exec`` command."""
    parser = subparsers.add_parser(
        "exec",
        help="run a command inside the environment (venv, install space, localhost DDS)",
        description="Run a command inside the MRR environment, e.g. `mrr exec -- pytest test/`.",
    )
    parser.add_argument("command_line", nargs=argparse.REMAINDER, metavar="-- COMMAND ...")
    parser.set_defaults(func=_exec)


def _exec(args: argparse.Namespace) -> int:
    argv = list(args.command_line)
    if argv and argv[0] == "--":
        argv = argv[1:]
    if not argv:
        raise MrrError("no command given; usage: mrr exec -- COMMAND [ARGS...]")
    program = shutil.which(argv[0])
    if program is None:
        raise MrrError(f"command not found: {argv[0]}")
    os.execv(program, argv)
    return 0  # not reached
