"""Every benchmark script starts: its imports resolve and it answers ``--help``.

The benchmarks are scripts, not modules, so no other test imports them; a module they use can
move or rename a name without any test noticing.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted(ROOT.glob("src/*/benchmarks/*.py"))


def test_there_are_benchmarks():
    assert len(SCRIPTS) >= 10


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: f"{p.parent.parent.name}/{p.name}")
def test_the_benchmark_starts(script: Path):
    done = subprocess.run(
        [sys.executable, str(script), "--help"],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    # an argparse script prints its usage; the three quick ones without options just run
    assert "usage" in done.stdout.lower() or done.stdout.lstrip().startswith("{")
