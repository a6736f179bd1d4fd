"""Thesis 5.4.2, initial position effects: the two criteria that rank the cart's placements.

The thesis compares waist starts T1 by "the required torque of each joint", wanting the one
whose "fluctuating value is less than others" (5.4.2, Figs. 5-16 and 5-21). Two figures
measure that, and they rank the placements differently:

* **fluctuation**, the peak-to-peak of each joint's torque along the door's arc, summed over
  the MRR joints: the criterion the text names;
* **size**, each joint's largest |tau| along the arc, summed over the same joints: what the
  torque plots show at a glance. At T1 = 0 the pull lies in the arm's vertical plane, so the
  waist's share of tau = J_b^T F_b (5.4), (5.5) starts at zero instead of about 10 N·m.

Both are computed from the same samples of tau, whichever source gives them: the model's walk
(``benchmarks/placement_study.py``) or the measured joint torques of the graph in steady
pulling (``mrr_bringup.demo``). Pure numpy, no ROS.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

#: The joints the thesis plots and compares (5.4.2): the three MRR modules of the arm.
MRR_JOINTS = ("waist", "shoulder", "elbow")

#: The ranking criteria: (key of the summed figure, what it measures).
CRITERIA = {
    "mrr_torque_p2p_sum_nm": "fluctuation: sum of each joint's peak-to-peak torque",
    "mrr_torque_peak_sum_nm": "size: sum of each joint's largest |torque|",
}


@dataclass(frozen=True)
class TorqueFigures:
    """The per-joint torque figures of one placement, N·m.

    Attributes:
        p2p: each joint's max(tau) - min(tau) over the samples.
        peak: each joint's max |tau| over the samples.
        std: each joint's standard deviation of tau over the samples.
    """

    p2p: dict[str, float]
    peak: dict[str, float]
    std: dict[str, float]

    def sums(self, joints: Sequence[str] = MRR_JOINTS) -> dict[str, float]:
        """The summed figures of :data:`CRITERIA` over ``joints``.

        Raises:
            KeyError: a joint of ``joints`` has no samples here.
        """
        return {
            "mrr_torque_p2p_sum_nm": float(sum(self.p2p[j] for j in joints)),
            "mrr_torque_peak_sum_nm": float(sum(self.peak[j] for j in joints)),
        }


def torque_figures(joint_names: Sequence[str], tau: ArrayLike) -> TorqueFigures:
    """Fluctuation and size of the joint torques of one placement.

    Args:
        joint_names: the n joints, in the column order of ``tau``.
        tau: k x n joint torques, N·m, one row per sample along the arc (k >= 1).

    Raises:
        ValueError: ``tau`` is not k x n with k >= 1, or holds a non-finite value.
    """
    try:
        t = np.asarray(tau, dtype=float)
    except ValueError as err:  # ragged rows
        raise ValueError(f"tau must be k x {len(joint_names)}: {err}") from err
    if t.ndim != 2 or t.shape[0] < 1 or t.shape[1] != len(joint_names):
        raise ValueError(
            f"tau must be k x {len(joint_names)} with k >= 1 (one column per joint), "
            f"got shape {t.shape}"
        )
    if not np.isfinite(t).all():
        raise ValueError("tau holds a non-finite value")
    p2p = t.max(axis=0) - t.min(axis=0)
    peak = np.abs(t).max(axis=0)
    std = t.std(axis=0)
    return TorqueFigures(
        p2p={n: float(v) for n, v in zip(joint_names, p2p, strict=True)},
        peak={n: float(v) for n, v in zip(joint_names, peak, strict=True)},
        std={n: float(v) for n, v in zip(joint_names, std, strict=True)},
    )


def rank(figures: Mapping[float, float]) -> list[float]:
    """The placements ordered best first (the smallest figure), ties in their given order.

    Args:
        figures: waist start, deg -> the criterion's figure for it.
    """
    return sorted(figures, key=lambda w: figures[w])


def ranking_text(order: Sequence[float]) -> str:
    """``0 < -30 < +30`` for the ranking ``[0, -30, 30]``: best first."""
    return " < ".join(f"{w:+.0f}" if w else "0" for w in order)
