"""The ``mrr`` command-line tool: one entry point with sub-commands.

Each sub-command lives in its own module under :mod:`mrr_bringup.commands` and exposes
``register(subparsers)``; that function adds an ``argparse`` sub-parser and sets ``func`` to a
callable ``func(args) -> int`` (the exit code). New commands slot in by adding a module, with no
change here.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from mrr_bringup import commands
from mrr_bringup.exceptions import USER_ERRORS


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every command module registered."""
    parser = argparse.ArgumentParser(
        prog="mrr",
        description="MRR modular robot arm: run nodes, bring up the graph, experiments, bags.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the ``mrr`` tool; returns the process exit code."""
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if extra and not getattr(args, "accepts_extra", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    if extra:
        args.extra = extra
    try:
        return int(args.func(args) or 0)
    except USER_ERRORS as exc:
        print(f"mrr {args.command}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
