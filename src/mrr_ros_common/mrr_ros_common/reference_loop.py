"""The bare reference loop: a periodic loop with nothing to do, the host's own late-cycle floor.

Benchmarks run it in a process of its own beside what they measure, for the same window, and
compare late-cycle fractions counted by one rule (a cycle starting more than 1.5 periods after
the previous one started)::

    python -m mrr_ros_common.reference_loop --rate 250 --duration 30 --realtime-priority 60

prints one JSON object. No ROS.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import threading
import time

from mrr_ros_common.periodic import run_periodic
from mrr_ros_common.realtime import describe_scheduling, make_realtime

#: A cycle starting more than this many periods after the previous one is late.
LATE_AFTER_PERIODS = 1.5


def reference_loop(rate: float, duration: float, priority: int) -> dict[str, object]:
    """Run the empty loop at ``rate`` Hz for ``duration`` s; its figures."""
    problem = make_realtime(priority)
    period = 1.0 / rate
    starts: list[float] = []
    stop = threading.Event()
    threading.Timer(duration, stop.set).start()
    run_periodic(period, lambda: starts.append(time.monotonic()), stop)
    gaps = [b - a for a, b in itertools.pairwise(starts)]
    late = sum(1 for gap in gaps if gap > LATE_AFTER_PERIODS * period)
    return {
        "cycles": len(starts),
        "cycle_rate_hz": (len(starts) - 1) / (starts[-1] - starts[0]) if len(starts) > 1 else 0.0,
        "late_cycles": late,
        "late_fraction": late / len(gaps) if gaps else None,
        "longest_gap_ms": 1e3 * max(gaps, default=0.0),
        "scheduling": describe_scheduling() if problem is None else problem,
    }


def main(argv: list[str] | None = None) -> int:
    """Command line: prints the figures as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=250.0, help="Hz")
    parser.add_argument("--duration", type=float, default=30.0, help="s")
    parser.add_argument("--realtime-priority", type=int, default=0, help="SCHED_FIFO, 0: off")
    args = parser.parse_args(argv)
    print(json.dumps(reference_loop(args.rate, args.duration, args.realtime_priority)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
