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
(:mod:`mrr_experiments.placement_study`) or the measured joint torques of the graph in steady
pulling (the demo's evaluation, whose entries :func:`placement_figures` and
:func:`placement_table` read). The torques compared are the MRR joints' only: the wrist joints'
are the DAUJ's (4-30) estimate, which the near-straight wrist amplifies (its J2 J1 is singular
at pitch 0). Pure numpy, no ROS.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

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


def placement_figures(entry: Mapping[str, Any]) -> dict[str, float | None]:
    """Thesis 5.4.2's two criteria of a placement run of the graph, from its joint torques.

    ``mrr_torque_p2p_sum_nm`` (fluctuation) and ``mrr_torque_peak_sum_nm`` (size) summed over
    :data:`MRR_JOINTS` in steady pulling, and the summed std beside them; None where the
    run has no steady samples of a joint.
    """
    out: dict[str, float | None] = {}
    for key, source in (
        ("mrr_torque_p2p_sum_nm", "torque_fluctuation_nm"),
        ("mrr_torque_peak_sum_nm", "torque_peak_nm"),
        ("mrr_torque_std_sum_nm", "torque_std_nm"),
    ):
        values = [(entry.get(source) or {}).get(j) for j in MRR_JOINTS]
        known = [float(v) for v in values if v is not None]
        out[key] = None if len(known) < len(values) else round(sum(known), 3)
    return out


def placement_table(entries: Sequence[Mapping[str, Any]]) -> str:
    """The placement table: both criteria of thesis 5.4.2, ranked, and the internal knob force.

    Fluctuation (peak-to-peak) and size (peak |tau|) of the MRR joints in steady pulling, each
    with its rank among the runs that reached the target, and the summed std; the internal
    force beside the commanded pull.
    """
    joints = MRR_JOINTS
    figures = [placement_figures(e) for e in entries]
    ranks: dict[str, list[float]] = {}
    for key in CRITERIA:
        done: dict[float, float] = {
            e["waist_start_deg"]: figure
            for e, f in zip(entries, figures, strict=True)
            if e.get("success") and (figure := f[key]) is not None
        }
        ranks[key] = rank(done)
    head = "| waist start deg | reached | " + " | ".join(f"{j} p-p / peak N·m" for j in joints)
    lines = [
        head + " | p-p sum N·m (rank) | peak sum N·m (rank) | sum of std N·m | F cmd N | "
        "internal peak / p95 N | internal peak % | message |",
        "|---" * (len(joints) + 9) + "|",
    ]
    for e, f in zip(entries, figures, strict=True):
        fl = e.get("torque_fluctuation_nm") or {}
        pk = e.get("torque_peak_nm") or {}
        cells = []
        for key in CRITERIA:
            w = e.get("waist_start_deg")
            place = ranks[key].index(w) + 1 if w in ranks[key] else "-"
            cells.append(f"{f[key]} ({place})")
        message = "" if e.get("success") else str(e.get("message", ""))[:90]
        lines.append(
            f"| {e.get('waist_start_deg')} | {'yes' if e.get('success') else 'NO'} | "
            + " | ".join(f"{fl.get(j)} / {pk.get(j)}" for j in joints)
            + f" | {' | '.join(cells)} | {f['mrr_torque_std_sum_nm']}"
            + f" | {e.get('mean_commanded_force_n')}"
            + f" | {e.get('peak_internal_force_n')} / {e.get('internal_force_p95_n')}"
            + f" | {e.get('internal_force_pct')} | {message} |"
        )
    lines.append("")
    for key, ranked in ranks.items():
        text = ranking_text(ranked) if ranked else "no placement reached the target"
        lines.append(f"- {CRITERIA[key]}: {text}")
    return "\n".join(lines)
