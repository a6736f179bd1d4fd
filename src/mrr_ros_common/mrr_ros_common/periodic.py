"""A loop that calls a step on absolute deadlines (a control thread's loop)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


def run_periodic(
    period: float | Callable[[], float],
    step: Callable[[], None],
    stop: threading.Event,
    keep_going: Callable[[], bool] = lambda: True,
    clock: Callable[[], float] = time.monotonic,
) -> None:
    """Call ``step`` every ``period`` s on absolute deadlines until ``stop`` is set.

    A cycle that starts more than one period late is not caught up: the schedule restarts from
    now (a burst of back-to-back cycles would only send stale commands faster). ``clock`` is
    the clock of the deadlines (``stop.wait`` sleeps on it; tests pass a fake pair). ``period``
    may be a callable, read every cycle, for a rate that changes while the loop runs.
    """
    period_now = period if callable(period) else lambda: period
    deadline = clock()
    while not stop.is_set() and keep_going():
        step_period = period_now()
        deadline += step_period
        delay = deadline - clock()
        if delay > 0.0:
            if stop.wait(delay):
                return
        elif delay < -step_period:
            deadline = clock()
        step()
