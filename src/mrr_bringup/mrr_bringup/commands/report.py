"""``mrr report BAG [-o DIR]``: PNG plots of a door-opening run and an index page, from a bag."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``report`` command."""
    parser = subparsers.add_parser(
        "report",
        help="plots (thesis Fig. 5-5..5-11 style) and an index page from a bag",
        description="Build PNG plots, a video of the run (run.mp4, PyBullet's offscreen "
        "renderer replaying the bag) and index.html/report.md from a bag alone: joint angles "
        "and torques against door angle, the wrist-centre path with the door arc, working "
        "modes, commanded vs measured pull force, door angle. Plots whose topics are missing "
        "are listed as skipped, with the reason.",
    )
    parser.add_argument("bag", type=Path, help="bag directory or .mcap file")
    parser.add_argument("-o", "--output", type=Path, help="output directory (default BAG_report)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--no-video", action="store_true", help="no run.mp4 (it takes a while)")
    parser.add_argument(
        "--gif", type=Path, default=None, help="also a small GIF of the video (every 5th frame)"
    )
    parser.set_defaults(func=_report)


def _report(args: argparse.Namespace) -> int:
    from mrr_bringup.report import build_report

    out = args.output or args.bag.with_name(args.bag.name.removesuffix(".mcap") + "_report")
    plots = build_report(
        args.bag, out, progress=not args.quiet, video=not args.no_video, gif=args.gif
    )
    for p in plots:
        status = str(p.path) if p.path else f"skipped: {p.skipped}"
        print(f"{p.name:<24} {status}")
    if (out / "run.mp4").exists() and not args.no_video:
        print(f"{'video':<24} {out / 'run.mp4'}")
    print(f"index: {out / 'index.html'}")
    return 0
