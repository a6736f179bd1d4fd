"""Cost of the supervisor's per-cycle numerics, old (np.linalg, numpy scalars) and new; JSON.

Run from the repository root::

    ./mrr exec -- python src/mrr_supervisor/benchmarks/bench_wrench_estimate.py [--calls 20000]

Times, in one run, in microseconds per call (median and minimum of five timings of
``--calls`` calls each):

- ``estimate_tool_wrench`` (every :meth:`DoorTask.step`) against the ``np.linalg.pinv`` it
  replaced, at a pull posture of the thesis arm (condition number of J_b about 10) and at a
  near-singular Jacobian, where it takes the pseudo-inverse as before;
- ``ForceController.limit`` and ``PullForceRegulator.update`` against their former
  numpy-scalar forms (reproduced below as they were);
- ``ArmModel.evaluate`` as it is now (the call a cycle makes; no old version to compare).

It also prints the largest relative difference between the old and the new wrench estimate
over 500 seeded postures, so the figures are of functions that agree.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import timeit
from collections.abc import Callable

import mrr_description
import numpy as np
from mrr_supervisor.force_control import (
    ForceController,
    PullForceRegulator,
    default_damping,
    door_pull_wrench,
    estimate_tool_wrench,
)
from mrr_supervisor.model import ArmModel, KinematicsSample

#: A pull posture of the thesis arm (the knob of App. B grasped), rad.
PULL_Q = np.array([0.0, -1.0, 0.7, 0.0, 0.3, 0.0])


# ---------------------------------------------------------------- the former versions
def estimate_pinv(sample: KinematicsSample, tau: np.ndarray, rcond: float = 1e-3) -> np.ndarray:
    """F_b = (J_b^T)^+ (tau - g) by np.linalg.pinv, as every cycle computed it."""
    tau = np.asarray(tau, dtype=float).reshape(-1)
    return np.linalg.pinv(sample.body_jacobian.T, rcond=rcond) @ (tau - sample.gravity)


def limit_numpy_scalars(controller: ForceController, base: np.ndarray, task: np.ndarray):
    """ForceController.limit iterating the arrays (numpy scalars)."""
    lim = controller.torque_limits
    base_c = np.clip(base, -lim, lim)
    room_hi = lim - base_c
    room_lo = -lim - base_c
    scale = 1.0
    for t, hi, lo in zip(task, room_hi, room_lo, strict=True):
        if t > hi:
            scale = min(scale, hi / t)
        elif t < lo:
            scale = min(scale, lo / t)
    scale = max(0.0, scale)
    tau = np.clip(base_c + scale * task, -lim, lim)
    saturated = (base != base_c) | (np.abs(tau) >= lim - 1e-12)
    return tau, scale, saturated


def regulator_update_np_clip(regulator: PullForceRegulator, measured: float, dt: float) -> float:
    """PullForceRegulator.update with np.isfinite and np.clip on floats."""
    if not np.isfinite(measured) or dt <= 0.0:
        return float(np.clip(regulator.integral, 0.0, regulator.max_force))
    error = regulator.speed - measured
    regulator.integral = float(
        np.clip(regulator.integral + regulator.k_i * error * dt, 0.0, regulator.max_force)
    )
    return float(np.clip(regulator.integral + regulator.k_p * error, 0.0, regulator.max_force))


# ---------------------------------------------------------------- timing
def per_call_us(fn: Callable[[], object], calls: int) -> dict[str, float]:
    """Median and minimum of five timings of ``calls`` calls, microseconds per call."""
    runs = [t / calls * 1e6 for t in timeit.repeat(fn, number=calls, repeat=5)]
    return {"median": round(statistics.median(runs), 3), "min": round(min(runs), 3)}


def pair(old: Callable[[], object], new: Callable[[], object], calls: int) -> dict[str, object]:
    """Both timed in the same run, the old one first."""
    old_us = per_call_us(old, calls)
    new_us = per_call_us(new, calls)
    return {
        "old_us": old_us,
        "new_us": new_us,
        "speedup_median": round(old_us["median"] / new_us["median"], 2),
    }


def agreement(arm: ArmModel, count: int = 500) -> dict[str, float]:
    """Largest relative difference of the wrench estimates, and the conditioning seen."""
    rng = np.random.default_rng(0)
    lo = np.maximum(arm.lower_limits, -np.pi)
    hi = np.minimum(arm.upper_limits, np.pi)
    worst, conditions = 0.0, []
    for q in rng.uniform(lo, hi, size=(count, arm.dof)):
        sample = arm.evaluate(q)
        tau = rng.normal(size=arm.dof) * 5.0
        old = estimate_pinv(sample, tau)
        new = estimate_tool_wrench(sample, tau)
        worst = max(worst, float(np.linalg.norm(new - old) / np.linalg.norm(old)))
        conditions.append(float(np.linalg.cond(sample.body_jacobian)))
    return {
        "wrench_rel": float(f"{worst:.3g}"),
        "cond_J_b_median": round(statistics.median(conditions), 1),
        "cond_J_b_max": float(f"{max(conditions):.3g}"),
    }


def main() -> None:
    """Time the supervisor's per-cycle calls, old against new, and print JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000, help="calls per timing")
    calls = parser.parse_args().calls
    arm = ArmModel(mrr_description.load(assembly="thesis_arm"))
    sample = arm.evaluate(PULL_Q)
    wrench = door_pull_wrench(30.0)
    tau = sample.gravity + sample.body_jacobian.T @ wrench
    # a Jacobian one singular value of which is 1e-6 of the largest: the pseudo-inverse path
    u, s, vt = np.linalg.svd(sample.body_jacobian)
    s[-1] = s[0] * 1e-6
    singular = dataclasses.replace(sample, body_jacobian=u @ np.diag(s) @ vt)
    controller = ForceController(arm, default_damping(arm, PULL_Q))
    task = sample.body_jacobian.T @ door_pull_wrench(200.0)  # saturates: the scaling loop runs
    qdot = np.full(arm.dof, 0.01)
    old_regulator = PullForceRegulator(speed=0.05, max_force=30.0)
    new_regulator = PullForceRegulator(speed=0.05, max_force=30.0)
    results = {
        "calls": calls,
        "estimate_tool_wrench": pair(
            lambda: estimate_pinv(sample, tau), lambda: estimate_tool_wrench(sample, tau), calls
        ),
        "estimate_tool_wrench_near_singular": pair(
            lambda: estimate_pinv(singular, tau),
            lambda: estimate_tool_wrench(singular, tau),
            calls,
        ),
        "force_limit": pair(
            lambda: limit_numpy_scalars(controller, sample.gravity, task),
            lambda: controller.limit(sample.gravity, task),
            calls,
        ),
        "regulator_update": pair(
            lambda: regulator_update_np_clip(old_regulator, 0.04, 0.004),
            lambda: new_regulator.update(0.04, 0.004),
            calls,
        ),
        "evaluate_now_us": per_call_us(lambda: arm.evaluate(PULL_Q), calls),
        "force_law_now_us": per_call_us(
            lambda: controller.compute(PULL_Q, qdot, wrench, sample), calls
        ),
        "max_difference_old_new": agreement(arm),
    }
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
