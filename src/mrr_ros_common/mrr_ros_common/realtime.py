"""Real-time scheduling of a control thread (Linux SCHED_FIFO), where the host allows it.

Every control loop here (a driver's cycle, the emulated firmware's tick) sleeps until an
absolute deadline and then has a few hundred microseconds of work. Under the default scheduler
a woken thread waits behind whatever else is running, and with a dozen busy processes on two
cores that wait exceeded half a period for several per cent of cycles. A SCHED_FIFO thread
runs as soon as its deadline passes. This is how ros2_control's controller manager and most
robot drivers run their loops (``thread_priority``); like them, a host that refuses (no root,
no ``CAP_SYS_NICE``, no rtprio limit) gets a clear message and the loop runs unprivileged.
"""

from __future__ import annotations

import math
import os

# the control threads' loop and the GIL hand-over interval live beside the other nodes' cycles
# in mrr_ros_common
from mrr_ros_common.control_process import SWITCH_INTERVAL, set_switch_interval
from mrr_ros_common.periodic import run_periodic

__all__ = [
    "SWITCH_INTERVAL",
    "StallMonitor",
    "describe_scheduling",
    "make_realtime",
    "run_periodic",
]

# SWITCH_INTERVAL: with CPython's default GIL hand-over of 5 ms, longer than a 4 ms period, a
# six-driver container fell from 250 to ~140 Hz (mrr_ros_common.control_process).


def _make_fifo(priority: int, threads: list[int] | None) -> str | None:
    """SCHED_FIFO at ``priority`` for ``threads`` (None: the calling thread); 0: nothing."""
    if priority == 0:
        return None
    if not 1 <= priority <= 99:
        return f"real-time priority {priority} is outside 1..99"
    if not hasattr(os, "sched_setscheduler"):
        return "this platform has no SCHED_FIFO"
    for tid in [0] if threads is None else threads:  # 0: the calling thread
        try:
            # Linux schedules threads, not processes: a thread id names one thread
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except ProcessLookupError:
            continue  # the thread ended meanwhile
        except OSError as exc:
            return (
                f"cannot run at SCHED_FIFO {priority} ({exc.strerror}); running unprivileged. "
                "Allow it with root, CAP_SYS_NICE or an rtprio limit (limits.conf)"
            )
    return None


def make_realtime(priority: int) -> str | None:
    """Move the calling thread to SCHED_FIFO at ``priority``; 0 leaves it as it is.

    Returns:
        None when done (or nothing asked), else why not, for the caller to report.
    """
    problem = _make_fifo(priority, None)
    if problem is None and priority:
        set_switch_interval()
    return problem


def make_threads_realtime(priority: int) -> str | None:
    """Move every thread of this process to SCHED_FIFO at ``priority``; 0 leaves them.

    For the threads beside a real-time control thread (the executor's, the middleware's): at
    normal priority, one of them that holds the interpreter lock, or a middleware lock, and is
    preempted holds the control thread up with it. Threads started later inherit the policy of
    the thread that starts them. Returns None when done, else why not.
    """
    try:
        threads = [int(tid) for tid in os.listdir("/proc/self/task")]
    except OSError as exc:
        return f"cannot list this process's threads ({exc.strerror})"
    return _make_fifo(priority, threads)


def describe_scheduling() -> str:
    """The calling thread's policy and priority, e.g. ``SCHED_FIFO 50`` or ``SCHED_OTHER``."""
    if not hasattr(os, "sched_getscheduler"):
        return "unknown"
    policy = os.sched_getscheduler(0)
    names = {os.SCHED_FIFO: "SCHED_FIFO", os.SCHED_RR: "SCHED_RR", os.SCHED_OTHER: "SCHED_OTHER"}
    name = names.get(policy, str(policy))
    if policy in (os.SCHED_FIFO, os.SCHED_RR):
        return f"{name} {os.sched_getparam(0).sched_priority}"
    return name


class StallMonitor:
    """Counts control cycles that began, or ran, ``threshold`` s or more late.

    A module's own watchdog (``module_watchdog_timeout``) trips when no command came for that
    long; its fault cannot tell whether the host's cycle ran long or was not run at all (the
    thread descheduled, or blocked before it). :meth:`check` returns a warning that says which,
    at most every ``log_interval`` s, and :attr:`stalls` counts them all.

    Args:
        threshold: a gap between cycle starts, or a cycle, this long is a stall, s (25 periods
            at 250 Hz; the demo's module watchdogs trip at 0.5 s).
        log_interval: fewest seconds between two warnings.
    """

    def __init__(self, threshold: float = 0.1, log_interval: float = 5.0) -> None:
        if not threshold > 0.0 or log_interval < 0.0:
            raise ValueError(f"threshold must be > 0 and log_interval >= 0 (s), got "
                             f"{threshold}, {log_interval}")  # fmt: skip
        self.threshold = threshold
        self.log_interval = log_interval
        self.stalls = 0
        self.longest = 0.0  # the longest gap or cycle seen, s
        self._last_start: float | None = None
        self._last_report = -math.inf

    def check(self, started: float, ended: float) -> str | None:
        """One cycle ran from ``started`` to ``ended`` (monotonic s); a warning, or None."""
        gap = started - self._last_start if self._last_start is not None else 0.0
        took = ended - started
        self._last_start = started
        self.longest = max(self.longest, gap, took)
        if gap < self.threshold and took < self.threshold:
            return None
        self.stalls += 1
        if ended - self._last_report < self.log_interval:
            return None
        self._last_report = ended
        return (
            f"control cycle stalled: {1e3 * gap:.0f} ms since the last cycle began, "
            f"{1e3 * took:.0f} ms in this one (stall {self.stalls}; no command went to the "
            "modules meanwhile)"
        )
