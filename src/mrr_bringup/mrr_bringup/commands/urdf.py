"""``mrr urdf [--assembly NAME] [--modules] [-o FILE]``: print the URDF of an arm assembly."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from mrr_bringup.exceptions import MrrError

if TYPE_CHECKING:
    from mrr_description import Assembly


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``urdf`` command."""
    parser = subparsers.add_parser(
        "urdf",
        help="print the URDF generated from an arm assembly (mrr_description)",
        description="Expand an assembly's module xacro macros into URDF and print it. "
        "With --modules, print the joint and CAN module table the assembly declares instead.",
    )
    parser.add_argument(
        "--assembly",
        default="thesis_arm",
        help="assembly name (see --list) or path to an assembly YAML file (default: thesis_arm)",
    )
    parser.add_argument("--list", action="store_true", help="list the available assemblies")
    parser.add_argument(
        "--modules", action="store_true", help="print joints and CAN modules, not the URDF"
    )
    parser.add_argument("-o", "--output", type=Path, help="write to FILE instead of stdout")
    parser.set_defaults(func=_urdf)


def _modules_table(assembly: Assembly) -> str:
    lines = [f"# {assembly.name}: {assembly.description}", "joints:"]
    for j in assembly.joints:
        lines.append(
            f"  {j.name:<13} module={j.module:<13} type={j.module_type:<13} "
            f"limits=[{math.degrees(j.lower):+.1f}, {math.degrees(j.upper):+.1f}] deg  "
            f"rated={j.rated_torque:g} N*m  can={','.join(j.can_modules)}"
        )
    lines.append("can_modules:")
    for m in assembly.can_modules:
        lines.append(
            f"  {m.name:<13} node_id={m.node_id:<4d} type={m.module_type:<13} "
            f"rated={m.rated_torque:g} N*m  joints={','.join(m.joints)}"
        )
    return "\n".join(lines) + "\n"


def _urdf(args: argparse.Namespace) -> int:
    try:
        import mrr_description
    except ImportError as exc:
        raise MrrError(
            f"mrr_description is not importable ({exc}); build the workspace (./mrr exec -- true)"
        ) from exc
    try:
        if args.list:
            text = "\n".join(mrr_description.list_assemblies()) + "\n"
        else:
            assembly = mrr_description.get_assembly(args.assembly)
            text = _modules_table(assembly) if args.modules else assembly.urdf()
    except mrr_description.DescriptionError as exc:
        raise MrrError(str(exc)) from exc
    if args.output is None:
        sys.stdout.write(text)
    else:
        try:
            args.output.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise MrrError(f"cannot write {args.output}: {exc.strerror}") from exc
    return 0
