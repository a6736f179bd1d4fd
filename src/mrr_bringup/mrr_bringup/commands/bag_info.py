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
        "chunk is kept; the unfinished original is kept as <file>.unfinalised); BAG may be the "
        "bag directory (metadata.yaml is rewritten too) or one .mcap file.",
    )
    parser.add_argument("bag", type=Path, help="bag directory or .mcap file")
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")
    parser.add_argument(
        "--recover", action="store_true", help="recover unfinalised files, rewrite metadata.yaml"
    )
    parser.set_defaults(func=_bag_info)


def _bag_info(args: argparse.Namespace) -> int:
    from mrr_bringup.bag_info import format_summary, summarize
    from mrr_bringup.recorder import BagError, is_finalised, recover_bag, recover_file

    if args.recover:
        if args.bag.is_dir():
            reports, _meta = recover_bag(args.bag)
        elif args.bag.suffix == ".mcap" and args.bag.is_file():
            # one file (the bag-info hint names the path it was given): recover it alone; a
            # bag directory's metadata.yaml is rewritten only when the directory is given
            reports = [] if is_finalised(args.bag) else [recover_file(args.bag)]
        else:
            raise BagError(f"'{args.bag}' is neither a bag directory nor an .mcap file")
        for r in reports:
            print(
                f"recovered {r.path.name}: {r.messages} messages in {r.chunks} chunks; "
                f"{r.discarded_bytes} bytes of an unfinished chunk dropped "
                f"(original kept as {r.original.name})"
            )
        if not reports:
            print(
                "every file was finalised"
                + ("; metadata.yaml rewritten from the files" if args.bag.is_dir() else "")
            )
    summary = summarize(args.bag)
    print(summary.to_json() if args.json else format_summary(summary))
    return 0
