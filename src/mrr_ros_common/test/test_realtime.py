"""Real-time scheduling helper and the periodic loop shared by the driver and its container."""

from __future__ import annotations

import threading
import time

import pytest
from mrr_ros_common.realtime import (
    StallMonitor,
    describe_scheduling,
    make_realtime,
    run_periodic,
)


def _in_thread(function):
    """Run ``function`` in a new thread (the scheduling change stays with that thread)."""
    out = {}
    thread = threading.Thread(target=lambda: out.update(result=function()))
    thread.start()
    thread.join(timeout=5.0)
    return out["result"]


def test_zero_leaves_the_thread_alone():
    before = describe_scheduling()
    assert _in_thread(lambda: (make_realtime(0), describe_scheduling())) == (None, before)


def test_out_of_range_priority_is_refused_with_a_reason():
    assert "outside 1..99" in make_realtime(150)
    assert "outside 1..99" in make_realtime(-1)


def test_fifo_is_applied_or_the_refusal_says_how_to_allow_it():
    problem, scheduling = _in_thread(lambda: (make_realtime(10), describe_scheduling()))
    if problem is None:  # privileged host: the calling thread, and only it, is SCHED_FIFO 10
        assert scheduling == "SCHED_FIFO 10"
        assert describe_scheduling() != "SCHED_FIFO 10"
    else:
        assert "cannot run at SCHED_FIFO 10" in problem and "CAP_SYS_NICE" in problem


def test_run_periodic_keeps_the_rate_and_stops_on_the_event():
    stop = threading.Event()
    starts: list[float] = []

    def step():
        starts.append(time.monotonic())
        if len(starts) == 20:
            stop.set()

    run_periodic(0.01, step, stop)
    assert len(starts) == 20
    # absolute deadlines: 19 periods span at least 19 * 10 ms (a stall may only add)
    assert starts[-1] - starts[0] >= 0.19 - 1e-3


class FakeTime:
    """A clock and a stop event whose ``wait`` advances that clock instead of sleeping."""

    def __init__(self) -> None:
        self.now = 0.0
        self.stopped = False

    def clock(self) -> float:
        return self.now

    def is_set(self) -> bool:
        return self.stopped

    def wait(self, delay: float) -> bool:
        self.now += delay
        return self.stopped


def test_run_periodic_does_not_catch_up_after_an_overrun():
    fake = FakeTime()
    starts: list[float] = []

    def step():
        starts.append(fake.now)
        if len(starts) == 3:
            fake.now += 0.055  # this cycle overran by five and a half periods
        if len(starts) == 3 + 5:
            fake.stopped = True

    run_periodic(0.01, step, fake, clock=fake.clock)
    # the late cycle runs at once, then the schedule restarts from it: no burst
    expected = [0.01, 0.02, 0.03, 0.085, 0.095, 0.105, 0.115, 0.125]
    assert all(abs(a - b) < 1e-9 for a, b in zip(starts, expected, strict=True)), starts


def test_a_cycle_late_by_less_than_a_period_keeps_the_schedule():
    fake = FakeTime()
    starts: list[float] = []

    def step():
        starts.append(fake.now)
        if len(starts) == 2:
            fake.now += 0.015  # overran by half a period: the next deadline has passed
        if len(starts) == 5:
            fake.stopped = True

    run_periodic(0.01, step, fake, clock=fake.clock)
    expected = [0.01, 0.02, 0.035, 0.04, 0.05]  # the late one at once, then on the old grid
    assert all(abs(a - b) < 1e-9 for a, b in zip(starts, expected, strict=True)), starts


def test_stall_monitor_tells_a_long_cycle_from_a_missed_one():
    monitor = StallMonitor(threshold=0.1, log_interval=5.0)
    t = 0.0
    for _ in range(100):  # 250 Hz, each cycle 1 ms: no stall
        assert monitor.check(t, t + 0.001) is None
        t += 0.004
    assert monitor.stalls == 0
    # the thread was not run for 345 ms: the gap, not the cycle, is the stall
    t += 0.345
    report = monitor.check(t, t + 0.001)
    assert report is not None and "349 ms since the last cycle began, 1 ms in this one" in report
    # a cycle that itself runs 150 ms, 1 s later: counted, but the warning waits its interval
    t += 1.0
    assert monitor.check(t, t + 0.15) is None
    assert monitor.stalls == 2
    assert monitor.longest == pytest.approx(1.0)
    t += 5.0
    report = monitor.check(t, t + 0.2)
    assert report is not None and "200 ms in this one (stall 3;" in report


def test_stall_monitor_refuses_a_bad_threshold():
    with pytest.raises(ValueError, match="threshold"):
        StallMonitor(threshold=0.0)
