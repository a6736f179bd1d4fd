"""Fixtures shared by every test in the workspace.

Each test gets its own ROS_DOMAIN_ID (and localhost-only discovery), so tests, and engineers
running tests side by side, never hear each other's nodes.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator
from pathlib import Path

import pytest

# Domains 110..229 are left to tests; `./mrr` itself uses 1..100 (see tools/env.sh).
_DOMAINS = itertools.cycle(
    [*range(110 + os.getpid() % 120, 230), *range(110, 110 + os.getpid() % 120)]
)


@pytest.fixture(autouse=True)
def isolated_ros_env(monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    """Give the test, and the processes it starts, a domain of its own; localhost only."""
    domain = str(next(_DOMAINS))
    monkeypatch.setenv("ROS_DOMAIN_ID", domain)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    yield domain


@pytest.fixture
def process_group(tmp_path: Path):
    """A ProcessGroup whose processes are stopped when the test ends, pass or fail."""
    from mrr_ros_common.process_group import ProcessGroup

    group = ProcessGroup(log_dir=tmp_path / "logs", env=dict(os.environ))
    try:
        yield group
    finally:
        group.stop()
