#!/usr/bin/env python3
"""Check the imports of the scripts that import-linter does not see: tests and benchmarks.

``lint-imports`` checks the packages against the layers of ``pyproject.toml``. The scripts
under ``src/<package>/test`` and ``src/<package>/benchmarks`` are not importable packages, so
this checks them against the same layer list, with one rule: a script sits in the layer of its
package, or in the experiments layer if that is higher (tests and benchmarks may use the shared
benches and the sim), and may import its layer and the layers below only. A test may also not
load another script by its file path (``spec_from_file_location``, ``runpy``): what a test
needs from a script belongs in a module.

Usage: tools/check_layers.py   (exit 1 and one line per violation when any)
"""

from __future__ import annotations

import ast
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: Scripts of a package this low or lower are placed in this layer.
SCRIPT_FLOOR = "mrr_experiments"
BY_PATH = ("spec_from_file_location", "run_path")


def layer_index() -> dict[str, int]:
    """Package -> layer number, 0 for the top, from the ``layers`` contract."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    (layers,) = [c["layers"] for c in config["contracts"] if c.get("id") == "layers"]
    return {pkg.strip(): i for i, layer in enumerate(layers) for pkg in layer.split("|")}


def imported_packages(tree: ast.AST) -> set[str]:
    """Top-level ``mrr_*`` packages a script imports (anywhere in it)."""
    found: set[str] = set()
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        found.update(n.split(".")[0] for n in names if n.startswith("mrr_"))
    return found


def loads_by_path(tree: ast.AST) -> bool:
    """Whether a script loads another file as a module by its path."""
    return any(
        isinstance(node, ast.Attribute | ast.Name)
        and (node.attr if isinstance(node, ast.Attribute) else node.id) in BY_PATH
        for node in ast.walk(tree)
    )


def violations() -> list[str]:
    """One message per backwards import or by-path load in a test or benchmark."""
    index = layer_index()
    problems: list[str] = []
    for package_dir in sorted((ROOT / "src").iterdir()):
        package = package_dir.name
        if package not in index:
            continue
        own = min(index[package], index[SCRIPT_FLOOR])
        for kind in ("test", "benchmarks"):
            for script in sorted((package_dir / kind).glob("*.py")):
                tree = ast.parse(script.read_text(encoding="utf-8"), filename=str(script))
                where = script.relative_to(ROOT)
                for imported in sorted(imported_packages(tree)):
                    if imported in index and index[imported] < own:
                        problems.append(
                            f"{where}: imports {imported}, a layer above {package}'s {kind}"
                        )
                if kind == "test" and loads_by_path(tree):
                    problems.append(f"{where}: loads a script by its path; import a module")
    return problems


def main() -> int:
    """Print the violations; 1 if any."""
    problems = violations()
    for line in problems:
        print(f"check_layers: {line}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
