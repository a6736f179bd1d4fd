#!/usr/bin/env python3
"""Run every test directory of the workspace in one pytest session.

A directory that holds ``test_*.py`` files is expected to yield tests, so pytest's exit code 5
("no tests collected") counts as a failure; directories without test files are not passed to
pytest at all. A failed test is rerun once (see below). Extra arguments go to pytest (e.g.
``-k driver``).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
NO_TESTS_COLLECTED = 5


def test_dirs() -> list[Path]:
    """Test directories (package ``test/`` dirs and the top-level ``test/``) holding tests."""
    candidates = [ROOT / "test", *sorted(ROOT.glob("src/*/test")), ROOT / "urdf" / "test"]
    return [d for d in candidates if d.is_dir() and any(d.glob("test_*.py"))]


def main() -> int:
    """Run pytest over the test directories; returns its exit code (5 becomes 1)."""
    dirs = test_dirs()
    if not dirs:
        print("run_tests: no test directories found; tests were expected", file=sys.stderr)
        return 1
    # One rerun of a failed test: the graph tests start several real-time Python processes on
    # a 2-core host, and a scheduler stall there is not a defect of the code under test. A real
    # failure fails twice; pytest's summary lists every rerun, so flakiness stays visible.
    cmd = [sys.executable, "-m", "pytest", "--reruns", "1", *map(str, dirs), *sys.argv[1:]]
    rc = subprocess.run(cmd, cwd=ROOT, check=False).returncode
    if rc == NO_TESTS_COLLECTED:
        print("run_tests: pytest collected no tests, but test files exist", file=sys.stderr)
        return 1
    return rc


if __name__ == "__main__":
    sys.exit(main())
