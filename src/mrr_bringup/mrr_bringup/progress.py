"""Progress of a door-opening task on the terminal: ``make demo`` and ``mrr open-door``.

A line at each stage change; on a terminal, a ``rich`` progress bar of the door angle toward
the target below them; when the output is not a terminal (a log, CI), plain lines instead of
the bar: one each time the door has opened another :data:`PLAIN_STEP_DEG`.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import IO, Any

#: Not on a terminal: one line per this many degrees of door opening.
PLAIN_STEP_DEG = 5.0


@dataclass
class StageLog:
    """The pure part: which lines an update produces (stage changes, plain angle steps)."""

    label: str = ""
    step_deg: float = PLAIN_STEP_DEG
    stage: str = ""
    _next_step: float = field(default=PLAIN_STEP_DEG, repr=False)
    _started: float = field(default_factory=time.monotonic, repr=False)

    def stage_line(self, stage: str, angle_deg: float, detail: str = "") -> str | None:
        """The line for a change to ``stage`` (None when the stage is the same)."""
        if not stage or stage == self.stage:
            return None
        self.stage = stage
        elapsed = time.monotonic() - self._started
        text = f"{self.label}{elapsed:6.1f} s  stage {stage:<10} door {angle_deg:6.2f} deg"
        return text + (f"  {detail}" if detail else "")

    def step_line(self, angle_deg: float, detail: str = "") -> str | None:
        """A plain line each time the door passes another ``step_deg`` (None in between)."""
        if not math.isfinite(angle_deg) or angle_deg < self._next_step:
            return None
        while self._next_step <= angle_deg:
            self._next_step += self.step_deg
        elapsed = time.monotonic() - self._started
        text = f"{self.label}{elapsed:6.1f} s  door {angle_deg:6.2f} deg"
        return text + (f"  {detail}" if detail else "")


class DoorProgress:
    """Shows one task: stage lines, and a bar (terminal) or angle lines (not a terminal)."""

    def __init__(
        self,
        target_deg: float,
        label: str = "",
        stream: IO[str] | None = None,
        tty: bool | None = None,
    ) -> None:
        self.stream = stream or sys.stdout
        self.tty = self.stream.isatty() if tty is None else tty
        self.log = StageLog(label=label)
        self._progress: Any = None
        self._task: Any = None
        if self.tty:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self._progress = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.completed:5.1f}/{task.total:.0f} deg"),
                TimeElapsedColumn(),
                TextColumn("{task.fields[detail]}"),
                console=Console(file=self.stream),
                transient=False,
            )
            self._progress.start()
            self._task = self._progress.add_task(f"{label}door", total=target_deg, detail="")

    def update(self, stage: str, angle_deg: float, detail: str = "") -> None:
        """A new stage and/or door angle; ``detail`` is shown beside it (pull, joint modes)."""
        line = self.log.stage_line(stage, angle_deg, detail)
        if self._progress is not None:
            if line:
                self._progress.console.print(line)
            completed = max(0.0, angle_deg) if math.isfinite(angle_deg) else 0.0
            self._progress.update(self._task, completed=completed, detail=detail)
            return
        for text in (line, self.log.step_line(angle_deg, detail)):
            if text:
                print(text, file=self.stream, flush=True)

    def note(self, text: str) -> None:
        """A line of its own (start-up steps), above the bar on a terminal."""
        line = f"{self.log.label}{text}"
        if self._progress is not None:
            self._progress.console.print(line)
        else:
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        """Stop the bar (leaves its last state on the screen)."""
        if self._progress is not None:
            self._progress.stop()
            self._progress = None
