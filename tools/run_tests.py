#!/usr/bin/env python3
"""Run every test directory of the workspace, one pytest session per directory.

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
    """Run pytest on each test directory in its own process; returns 0 only if all pass.

    One session per directory (as ``colcon test`` does per package) keeps the in-process ROS
    tests of one package from sharing an interpreter, and its threads, with another's.
    """
    dirs = test_dirs()
    if not dirs:
        print("run_tests: no test directories found; tests were expected", file=sys.stderr)
        return 1
    failed: list[str] = []
    for directory in dirs:
        rel = directory.relative_to(ROOT)
        print(f"run_tests: {rel}", flush=True)
        # One rerun of a failed test: the graph tests start several real-time Python processes
        # on a 2-core host, and a scheduler stall there is not a defect of the code under test.
        # A real failure fails twice; pytest's summary lists every rerun, so flakiness shows.
        cmd = [sys.executable, "-m", "pytest", "--reruns", "1", str(directory), *sys.argv[1:]]
        rc = subprocess.run(cmd, cwd=ROOT, check=False).returncode
        if rc == NO_TESTS_COLLECTED:
            print(f"run_tests: {rel}: pytest collected no tests, but test files exist",
                  file=sys.stderr)  # fmt: skip
        if rc != 0:
            failed.append(f"{rel} (exit {rc})")
    if failed:
        print(f"run_tests: FAILED in {', '.join(failed)}", file=sys.stderr)
        return 1
    print(f"run_tests: all {len(dirs)} test directories passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
