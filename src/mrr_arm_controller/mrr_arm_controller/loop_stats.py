"""Figures of a periodic loop: compute time per cycle and late cycles (pure, no ROS)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from mrr_model.quantiles import nearest_rank


@dataclass(frozen=True)
class LoopFigures:
    """What :meth:`LoopStats.figures` reports (times in ms)."""

    cycles: int
    late_cycles: int
    late_percent: float
    rate_hz: float
    compute_p50_ms: float
    compute_p99_ms: float
    compute_max_ms: float

    def as_dict(self) -> dict[str, float | int]:
        """The figures by name, rounded for /diagnostics and JSON."""
        return {
            "cycles": self.cycles,
            "late_cycles": self.late_cycles,
            "late_percent": round(self.late_percent, 3),
            "rate_hz": round(self.rate_hz, 2),
            "compute_p50_ms": round(self.compute_p50_ms, 4),
            "compute_p99_ms": round(self.compute_p99_ms, 4),
            "compute_max_ms": round(self.compute_max_ms, 4),
        }


class LoopStats:
    """Cycle starts and compute times of a loop of ``period`` s.

    A cycle is late when it starts more than ``late_fraction`` of a period after its deadline,
    which is the previous start plus one period (the same rule as the bare reference loop of
    ``bench_driver_graph.py``). Compute time is kept over the last ``window`` cycles.
    """

    def __init__(self, period: float, window: int = 5000, late_fraction: float = 0.5) -> None:
        self.period = period
        self._late_after = period * (1.0 + late_fraction)
        self._compute: deque[float] = deque(maxlen=window)
        self._starts: deque[float] = deque(maxlen=window)
        self.cycles = 0
        self.late_cycles = 0
        self._last_start: float | None = None

    def record(self, started: float, ended: float) -> None:
        """One cycle that started at ``started`` and ended at ``ended`` (monotonic s)."""
        if self._last_start is not None and started - self._last_start > self._late_after:
            self.late_cycles += 1
        self._last_start = started
        self.cycles += 1
        self._starts.append(started)
        self._compute.append(ended - started)

    def figures(self) -> LoopFigures:
        """The figures so far (late counts over every cycle; times over the window)."""
        # selected in numpy, not sorted(): this runs beside the loop (mrr_model.quantiles)
        p50, p99, top = (
            nearest_rank(self._compute, (0.5, 0.99, 1.0)) if self._compute else (0, 0, 0)
        )
        starts = self._starts
        rate = (len(starts) - 1) / (starts[-1] - starts[0]) if len(starts) > 1 else 0.0
        return LoopFigures(
            cycles=self.cycles,
            late_cycles=self.late_cycles,
            late_percent=100.0 * self.late_cycles / self.cycles if self.cycles else 0.0,
            rate_hz=rate if starts and starts[-1] > starts[0] else 0.0,
            compute_p50_ms=1e3 * p50,
            compute_p99_ms=1e3 * p99,
            compute_max_ms=1e3 * top,
        )


class SectionStats:
    """Time per cycle of each named step of a loop (read, update, write), over a window."""

    def __init__(self, names: tuple[str, ...], window: int = 5000) -> None:
        self.names = names
        self._times = {name: deque(maxlen=window) for name in names}

    def record(self, *seconds: float) -> None:
        """One cycle's time of each step, in the order of ``names``."""
        for name, value in zip(self.names, seconds, strict=True):
            self._times[name].append(value)

    def as_dict(self) -> dict[str, float]:
        """``<step>_p50_ms`` and ``<step>_p99_ms`` of each step."""
        out: dict[str, float] = {}
        for name in self.names:
            times = self._times[name]
            p50, p99 = nearest_rank(times, (0.5, 0.99)) if times else (0.0, 0.0)
            out[f"{name}_p50_ms"] = round(1e3 * p50, 4)
            out[f"{name}_p99_ms"] = round(1e3 * p99, 4)
        return out
