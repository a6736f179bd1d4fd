"""nearest_rank: the same samples as indexing the sorted list, without sorting."""

from __future__ import annotations

import math
import random

from mrr_model.quantiles import nearest_rank


def test_nearest_rank_matches_the_sorted_list_for_random_windows() -> None:
    rng = random.Random(7)
    for n in (1, 2, 3, 10, 999, 5000):
        values = [rng.gauss(0.0, 1.0) for _ in range(n)]
        ordered = sorted(values)
        fractions = (0.0, 0.5, 0.99, 1.0)
        expected = [ordered[min(n - 1, int(q * n))] for q in fractions]
        assert nearest_rank(values, fractions) == expected


def test_no_values_give_nan() -> None:
    assert all(math.isnan(v) for v in nearest_rank([], (0.5, 0.99)))
