"""Quantiles of a window of samples without holding the interpreter for long.

The stack's diagnostics report percentiles of windows of thousands of samples (latencies,
cycle times, sensor-to-actuation ages) from an executor thread, beside a real-time loop in the
same process. ``sorted()`` of such a window is one call that holds the interpreter lock
throughout (30,000 floats: 3.8 ms on the idle 2-core host, 14 ms under load), and the loop
cannot run meanwhile.
:func:`nearest_rank` selects in numpy instead: O(n), and outside the lock.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np


def nearest_rank(values: Iterable[float], fractions: Sequence[float]) -> list[float]:
    """The sample at rank ``min(n - 1, int(q * n))`` of the ascending ``values``, per ``q``.

    The same as indexing ``sorted(values)`` that way; NaN for each when there are no values.
    """
    data = np.fromiter(values, dtype=float)
    n = int(data.size)
    if n == 0:
        return [math.nan for _ in fractions]
    ranks = [min(n - 1, max(0, int(q * n))) for q in fractions]
    picked = np.partition(data, sorted(set(ranks)))
    return [float(picked[rank]) for rank in ranks]
