"""``mrr bag-info BAG``: topics, types, counts, rates, duration and size of a bag."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``bag-info`` command."""
    parser = subparsers.add_parser(
        "bag-info",
        help="show what a bag (directory or .mcap file) holds",
        description="Topics, types, message counts, rates, duration and size of a bag. "
        "With --recover, first finalise files a killed recorder left unfinished (every complete "
        "chunk is kept; the unfinished original is kept as <file>.unfinalised).",
    )
    parser.add_argument("bag", type=Path, help="bag directory or .mcap file")
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")
    parser.add_argument(
        "--recover", action="store_true", help="recover unfinalised files, rewrite metadata.yaml"
    )
    parser.set_defaults(func=_bag_info)


def _bag_info(args: argparse.Namespace) -> int:
    from mrr_bringup.bag_info import format_summary, summarize
    from mrr_bringup.recorder import BagError, recover_bag

    if args.recover:
        if not args.bag.is_dir():
            raise BagError(f"--recover needs a bag directory, not '{args.bag}'")
        reports, _meta = recover_bag(args.bag)
        for r in reports:
            print(
                f"recovered {r.path.name}: {r.messages} messages in {r.chunks} chunks; "
                f"{r.discarded_bytes} bytes of an unfinished chunk dropped "
                f"(original kept as {r.original.name})"
            )
        if not reports:
            print("every file was finalised; metadata.yaml rewritten from the files")
    summary = summarize(args.bag)
    print(summary.to_json() if args.json else format_summary(summary))
    return 0
