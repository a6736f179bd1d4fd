"""Task-level safety with real processes (issue 22): a hang of the arm controller mid-pull.

The demo's graph (the sim and the arm controller) runs one force goal through
:func:`mrr_bringup.demo.run_case`. Once the door is pulled past 3 deg, the test stops the
controller process (SIGSTOP) for 300 ms, then lets it go on (SIGCONT). The sim is the stand-in
hardware: it keeps running, so its ground truth says what the door and the joints did.

- the modules' watchdogs (50 ms) take over during the hang: they hold, and the door stays put;
- on resuming, the supervisor's first cycle sees that it ran late beyond ``max_cycle_gap``: it
  stops pulling before it acts on anything, holds, and aborts the goal naming the cause;
- the task does not carry on after the process resumes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.graph


class HangInjector:
    """Stands in for the run's progress display; stops the controller once, mid-pull."""

    def __init__(self, port: int, hang: float, after_deg: float = 3.0) -> None:
        self.port = port
        self.hang = hang
        self.after_deg = after_deg
        self.injected_at_deg: float | None = None
        self.stages: list[str] = []

    def _controller_pid(self) -> int:
        found = subprocess.run(
            ["pgrep", "-f", f"arm_controller.*can.port:={self.port}"],
            capture_output=True,
            text=True,
            check=False,
        ).stdout.split()
        assert len(found) == 1, f"arm controller on port {self.port}: {found}"
        return int(found[0])

    def note(self, text: str) -> None:
        del text

    def update(self, stage: str, angle_deg: float, detail: str = "") -> None:
        del detail
        if not self.stages or self.stages[-1] != stage:
            self.stages.append(stage)
        if self.injected_at_deg is None and stage == "pull" and angle_deg > self.after_deg:
            pid = self._controller_pid()
            self.injected_at_deg = angle_deg
            os.kill(pid, signal.SIGSTOP)
            time.sleep(self.hang)
            os.kill(pid, signal.SIGCONT)

    def close(self) -> None:
        pass


def test_a_300_ms_hang_of_the_controller_mid_pull_stops_the_task_and_names_the_cause(
    tmp_path: Path,
) -> None:
    from mrr_bringup.demo import RunSpec, _can_port, default_graph, run_case

    injector = HangInjector(_can_port(0), hang=0.3)
    entry = run_case(
        RunSpec("hang", "force"),
        tmp_path,
        default_graph(),
        progress=injector,  # type: ignore[arg-type]
        result_timeout=120.0,
    )
    assert injector.injected_at_deg is not None, injector.stages
    assert entry["success"] is False, entry
    assert "hung or stalled" in entry["message"], entry["message"]
    assert "pull" not in injector.stages[injector.stages.index("pull") + 1 :], injector.stages
    # the sim's truth: the door stayed where the hang found it (within 1 deg)
    moved = entry["door_angle_deg"] - injector.injected_at_deg
    assert abs(moved) < 1.0, (injector.injected_at_deg, entry["door_angle_deg"])
