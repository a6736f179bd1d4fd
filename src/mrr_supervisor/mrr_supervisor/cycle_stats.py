"""Timing of the supervisor's control cycle: rate, late cycles, state-to-command latency.

No rclpy here; the node feeds times (s) in and reads the figures out for the action result and
``/diagnostics``. A cycle is *late* when it begins more than ``late_factor`` periods after the
previous one (1.5 by default, the same rule the joint drivers use), i.e. at least one cycle's
command went out a period late. The latency of a cycle is the time from the arrival of the
oldest module state it used to the publication of the commands computed from it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mrr_supervisor.exceptions import ConfigError


@dataclass(frozen=True)
class CycleSummary:
    """Figures of one stretch of cycles.

    Attributes:
        cycles: cycles counted.
        late_cycles: cycles that began more than ``late_factor`` periods after the previous.
        rate_hz: cycles per second over the stretch (0 with fewer than two cycles).
        latency_p50_ms: median state-to-command latency, ms (0 without samples).
        latency_p99_ms: 99th percentile of it, ms.
        latency_max_ms: largest, ms.
        compute_p99_ms: 99th percentile of the time spent inside a cycle, ms.
    """

    cycles: int
    late_cycles: int
    rate_hz: float
    latency_p50_ms: float
    latency_p99_ms: float
    latency_max_ms: float
    compute_p99_ms: float

    def as_dict(self) -> dict[str, float | int]:
        """The figures as a JSON-friendly dict."""
        return {
            "cycles": self.cycles,
            "late_cycles": self.late_cycles,
            "control_rate_hz": round(self.rate_hz, 2),
            "latency_p50_ms": round(self.latency_p50_ms, 3),
            "latency_p99_ms": round(self.latency_p99_ms, 3),
            "latency_max_ms": round(self.latency_max_ms, 3),
            "compute_p99_ms": round(self.compute_p99_ms, 3),
        }


class CycleMonitor:
    """Counts cycles and late cycles and keeps latency samples since the last :meth:`reset`.

    Args:
        period: nominal cycle period, s (> 0).
        late_factor: a gap above ``late_factor * period`` counts as a late cycle (> 1).
        max_samples: latency samples kept (the oldest are dropped beyond it).
    """

    def __init__(self, period: float, late_factor: float = 1.5, max_samples: int = 200_000):
        if not period > 0.0:
            raise ConfigError(f"cycle period must be > 0 s, got {period}")
        if not late_factor > 1.0:
            raise ConfigError(f"late_factor must be > 1, got {late_factor}")
        self.period = float(period)
        self.late_factor = float(late_factor)
        self.max_samples = int(max_samples)
        self.reset()

    def reset(self) -> None:
        """Start a new stretch (e.g. at the start of a task)."""
        self.cycles = 0
        self.late_cycles = 0
        self._first: float | None = None
        self._last: float | None = None
        self._latency: list[float] = []
        self._compute: list[float] = []

    def begin(self, now: float) -> bool:
        """A cycle begins at ``now`` (s); returns True if it is late."""
        late = self._last is not None and now - self._last > self.late_factor * self.period
        if self._first is None:
            self._first = now
        self._last = now
        self.cycles += 1
        if late:
            self.late_cycles += 1
        return late

    def record(self, latency: float | None, compute: float) -> None:
        """One cycle's state-to-command latency (s; None: no command sent) and compute time (s)."""
        if len(self._compute) >= self.max_samples:
            del self._compute[: self.max_samples // 10]
            del self._latency[: self.max_samples // 10]
        self._compute.append(float(compute))
        if latency is not None:
            self._latency.append(float(latency))

    def summary(self) -> CycleSummary:
        """The figures so far."""
        span = (self._last - self._first) if self._first is not None and self._last else 0.0
        rate = (self.cycles - 1) / span if self.cycles > 1 and span > 0.0 else 0.0
        lat = np.asarray(self._latency) * 1e3
        comp = np.asarray(self._compute) * 1e3
        return CycleSummary(
            cycles=self.cycles,
            late_cycles=self.late_cycles,
            rate_hz=rate,
            latency_p50_ms=float(np.percentile(lat, 50)) if lat.size else 0.0,
            latency_p99_ms=float(np.percentile(lat, 99)) if lat.size else 0.0,
            latency_max_ms=float(lat.max()) if lat.size else 0.0,
            compute_p99_ms=float(np.percentile(comp, 99)) if comp.size else 0.0,
        )
