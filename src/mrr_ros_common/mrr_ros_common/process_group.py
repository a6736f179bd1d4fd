"""Start a set of node processes by package/executable name and stop them all, whatever happens.

Used by the graph tests and by bring-up. Each process's output goes to a log file (so a chatty
node can never block on a full pipe), and ``stop()`` sends SIGINT, waits, then SIGKILLs.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from mrr_ros_common.ament_run import resolve_executable


def stop_process_groups(
    popens: list[subprocess.Popen], timeout: float, *, in_turn: bool = False
) -> None:
    """SIGINT each process's group (in the order given), SIGKILL what is left after ``timeout``.

    ``in_turn``: each one is stopped (or killed after ``timeout``) before the next is told to
    stop, so a process can still rely on those after it while it shuts down (the arm
    controller commands its modules to hold while the sim, their stand-in, still runs).
    The processes must have been started with ``start_new_session=True``.
    """
    if in_turn:
        for popen in popens:
            stop_process_groups([popen], timeout)
        return
    for popen in popens:
        if popen.poll() is None:
            os.killpg(popen.pid, signal.SIGINT)
    deadline = time.monotonic() + timeout
    for popen in popens:
        try:
            popen.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(popen.pid, signal.SIGKILL)
            popen.wait()


@dataclass
class ManagedProcess:
    """One started process and where its output goes."""

    name: str
    popen: subprocess.Popen
    log_path: Path

    def output(self) -> str:
        """Everything the process has printed so far."""
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def alive(self) -> bool:
        """True while the process runs."""
        return self.popen.poll() is None


@dataclass
class ProcessGroup:
    """Processes started together and stopped together (a context manager)."""

    log_dir: Path
    env: dict[str, str] | None = None
    processes: list[ManagedProcess] = field(default_factory=list)

    def start(
        self, package: str, executable: str, *args: str, name: str | None = None
    ) -> ManagedProcess:
        """Start ``executable`` of ``package`` (resolved like ``ros2 run``) with ``args``."""
        path = resolve_executable(package, executable)
        name = name or executable
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f"{name}.log"
        with log_path.open("wb") as log:
            popen = subprocess.Popen(
                [path, *args],
                stdout=log,
                stderr=subprocess.STDOUT,
                env=self.env,
                start_new_session=True,  # Ctrl-C in a terminal reaches us, and we forward it
            )
        proc = ManagedProcess(name=name, popen=popen, log_path=log_path)
        self.processes.append(proc)
        return proc

    def stop(self, timeout: float = 5.0) -> dict[str, int]:
        """SIGINT every process, SIGKILL what is left after ``timeout`` s; returns exit codes."""
        stop_process_groups([proc.popen for proc in self.processes], timeout)
        return {proc.name: proc.popen.returncode for proc in self.processes}

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()
