"""Process-wide settings for a node whose control cycle shares the process with an executor.

Two CPython mechanisms delay a cycle thread that has woken on time:

* **The interpreter lock.** A thread that wakes while another thread of the process runs
  Python code waits until that thread hands the lock over: by default after up to 5 ms, more
  than a 4 ms period. :data:`SWITCH_INTERVAL` asks for a hand-over every 0.5 ms.
* **The cyclic garbage collector.** Its full passes walk every tracked object: the node, its
  model, the imported modules. :func:`freeze_startup` moves what start-up built (and what the
  process keeps for its lifetime) out of those passes (``gc.freeze``); the collector then walks
  only what the cycles allocate since.

The joint drivers and the sim did both already; :func:`tune_control_process` is the same for
the supervisor and the wrist node.
"""

from __future__ import annotations

import gc
import sys
import time

#: GIL hand-over interval of a process with a control cycle, s (CPython's default: 5 ms).
SWITCH_INTERVAL = 0.0005


def set_switch_interval(interval: float = SWITCH_INTERVAL) -> None:
    """Ask for a GIL hand-over at least every ``interval`` s (never lengthens the present one)."""
    sys.setswitchinterval(min(sys.getswitchinterval(), interval))


def freeze_startup() -> None:
    """Collect once, then keep every object alive now out of the collector's later passes."""
    gc.collect()
    gc.freeze()


def tune_control_process(interval: float = SWITCH_INTERVAL) -> None:
    """Both, once the node is built and before its cycle starts."""
    set_switch_interval(interval)
    freeze_startup()


class CollectorClock:
    """Wall time the garbage collector spent, process-wide, since the clock was made (s).

    A collector pass stops every thread of the process; a control or firmware loop that
    stalled can subtract this to say whether the collector was the cause.
    """

    def __init__(self) -> None:
        self.total = 0.0
        self.longest = 0.0
        self._began = 0.0
        gc.callbacks.append(self._on_gc)

    def _on_gc(self, phase: str, info: dict) -> None:
        del info
        now = time.perf_counter()
        if phase == "start":
            self._began = now
        else:
            took = now - self._began
            self.total += took
            self.longest = max(self.longest, took)

    def close(self) -> None:
        """Stop timing (remove the callback)."""
        if self._on_gc in gc.callbacks:
            gc.callbacks.remove(self._on_gc)
