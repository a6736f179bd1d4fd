"""Cost of the wrist's per-cycle numerics: closed-form 2x2 SVD against np.linalg; prints JSON.

Run from the repository root::

    ./mrr exec -- python src/mrr_wrist/benchmarks/bench_dauj_svd.py [--calls 20000]

Times, in one run, each function of :mod:`mrr_wrist.dauj` the wrist calls every cycle against
the numpy formulation it replaced (reproduced below as it was: ``np.linalg.svd`` on the 2x2
J2 J1, the Jacobians as 2x2 arrays), in microseconds per call: the median and the minimum of
five timings of ``--calls`` calls each. It also prints the largest difference between the two
over 2000 seeded wrist configurations (torques in N·m, relative for the condition number), so
the figures are of functions that agree. ``joint_state`` is the whole per-cycle state mapping
of :mod:`mrr_wrist.wrist_core` (forward, (4-18), the (4-30) estimate), as it is now.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import timeit
from collections.abc import Callable

import numpy as np
from mrr_protocol.codec import Mode

from mrr_wrist import dauj, wrist_core

PHI = dauj.DEFAULT_PHI
MAX_CONDITION = 1.0 / np.finfo(float).eps


# ---------------------------------------------------------------- the numpy versions
def jacobian_numpy(theta1: float, theta3: float, phi: float) -> np.ndarray:
    """J2 J1 as the product of the two 2x2 arrays."""
    alpha, beta = dauj.motor_to_ab(theta1, theta3, phi)
    return dauj.jacobian_ab_to_pitch_yaw(alpha, beta) @ dauj.jacobian_motor_to_ab(
        theta1, theta3, phi
    )


def estimate_numpy(
    theta1: float, theta3: float, tau1: float, tau3: float, phi: float
) -> tuple[float, float, float]:
    """The damped (4-30) through np.linalg.svd: (tau_pitch, tau_yaw, condition number)."""
    u, s, vt = np.linalg.svd(jacobian_numpy(theta1, theta3, phi))
    s_max, s_min = float(s[0]), float(s[1])
    condition = s_max / s_min if s_min > s_max / MAX_CONDITION else MAX_CONDITION
    threshold = s_max / dauj.DAMPING_CONDITION
    lambda_sq = np.where(s < threshold, threshold**2 * (1.0 - (s / threshold) ** 2), 0.0)
    tau = u @ (s / (s**2 + lambda_sq) * (vt @ np.array([tau1, tau3])))
    return float(tau[0]), float(tau[1]), float(condition)


def condition_numpy(theta1: float, theta3: float, phi: float) -> float:
    """sigma_max / sigma_min through np.linalg.svd(compute_uv=False)."""
    s = np.linalg.svd(jacobian_numpy(theta1, theta3, phi), compute_uv=False)
    return float(s[0] / s[1]) if s[1] > s[0] / MAX_CONDITION else float(MAX_CONDITION)


def velocities_numpy(theta1: float, theta3: float, rate1: float, rate3: float, phi: float):
    """(4-18) as a matrix-vector product."""
    rates = jacobian_numpy(theta1, theta3, phi) @ np.array([rate1, rate3])
    return float(rates[0]), float(rates[1])


def motor_torques_numpy(theta1: float, theta3: float, tau_p: float, tau_y: float, phi: float):
    """(4-28) as J1^T (J2^T tau) on arrays."""
    alpha, beta = dauj.motor_to_ab(theta1, theta3, phi)
    j1 = dauj.jacobian_motor_to_ab(theta1, theta3, phi)
    j2 = dauj.jacobian_ab_to_pitch_yaw(alpha, beta)
    tau = j1.T @ (j2.T @ np.array([tau_p, tau_y]))
    return float(tau[0]), float(tau[1])


# ---------------------------------------------------------------- timing
def per_call_us(fn: Callable[[], object], calls: int) -> dict[str, float]:
    """Median and minimum of five timings of ``calls`` calls, microseconds per call."""
    runs = [t / calls * 1e6 for t in timeit.repeat(fn, number=calls, repeat=5)]
    return {"median": round(statistics.median(runs), 3), "min": round(min(runs), 3)}


def pair(old: Callable[[], object], new: Callable[[], object], calls: int) -> dict[str, object]:
    """Both timed in the same run, the old one first."""
    numpy_us = per_call_us(old, calls)
    closed_us = per_call_us(new, calls)
    return {
        "numpy_us": numpy_us,
        "closed_form_us": closed_us,
        "speedup_median": round(numpy_us["median"] / closed_us["median"], 2),
    }


def agreement(count: int = 2000) -> dict[str, float]:
    """Largest differences between the two versions over seeded configurations."""
    rng = np.random.default_rng(0)
    worst = dict.fromkeys(
        ("estimate_torque_abs", "condition_rel_below_1e3", "velocity_abs", "motor_torque_abs"),
        0.0,
    )

    def note(name: str, new: tuple[float, ...], old: tuple[float, ...]) -> None:
        worst[name] = max(worst[name], *(abs(a - b) for a, b in zip(new, old, strict=True)))

    for k in range(count):
        pitch, yaw = rng.uniform(-dauj.PITCH_YAW_LIMIT, dauj.PITCH_YAW_LIMIT, 2)
        if k % 4 == 0:  # towards the straight wrist
            pitch, yaw = pitch * 10.0 ** -(k % 13), yaw * 10.0 ** -(k % 13)
        theta = dauj.inverse(float(pitch), float(yaw), PHI)
        tau = rng.normal(0.0, 3.0, 2)
        est = dauj.estimate_output_torques(*theta, *tau, PHI)
        old = estimate_numpy(*theta, *tau, PHI)
        note("estimate_torque_abs", (est.tau_pitch, est.tau_yaw), old[:2])
        if old[2] < 1e3:
            rel = abs(dauj.condition_number(*theta, PHI) / condition_numpy(*theta, PHI) - 1.0)
            worst["condition_rel_below_1e3"] = max(worst["condition_rel_below_1e3"], rel)
        note(
            "velocity_abs",
            dauj.output_velocities(*theta, *tau, PHI),
            velocities_numpy(*theta, *tau, PHI),
        )
        note(
            "motor_torque_abs",
            dauj.motor_torques(*theta, *tau, PHI),
            motor_torques_numpy(*theta, *tau, PHI),
        )
    return {name: float(f"{value:.3g}") for name, value in worst.items()}


def main() -> None:
    """Time the wrist's per-cycle calls, old against new, and print JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000, help="calls per timing")
    calls = parser.parse_args().calls
    theta = dauj.inverse(math.radians(12.0), math.radians(-7.0), PHI)
    jac = dauj.jacobian_motor_to_pitch_yaw(*theta, PHI)
    entries = tuple(float(x) for x in jac.ravel())
    m1 = wrist_core.MotorSample(0.1, 0.01, 0.2, 0.3, 0.0, int(Mode.TORQUE))
    m3 = wrist_core.MotorSample(-0.1, 0.01, 0.2, 0.3, 0.0, int(Mode.TORQUE))
    results = {
        "calls": calls,
        "svd_2x2": pair(lambda: np.linalg.svd(jac), lambda: dauj.svd_2x2(*entries), calls),
        "singular_values_2x2": pair(
            lambda: np.linalg.svd(jac, compute_uv=False),
            lambda: dauj.singular_values_2x2(*entries),
            calls,
        ),
        "jacobian_motor_to_pitch_yaw": pair(
            lambda: jacobian_numpy(*theta, PHI),
            lambda: dauj.jacobian_motor_to_pitch_yaw(*theta, PHI),
            calls,
        ),
        "estimate_output_torques": pair(
            lambda: estimate_numpy(*theta, 0.3, -0.2, PHI),
            lambda: dauj.estimate_output_torques(*theta, 0.3, -0.2, PHI),
            calls,
        ),
        "condition_number": pair(
            lambda: condition_numpy(*theta, PHI),
            lambda: dauj.condition_number(*theta, PHI),
            calls,
        ),
        "output_velocities": pair(
            lambda: velocities_numpy(*theta, 0.1, 0.2, PHI),
            lambda: dauj.output_velocities(*theta, 0.1, 0.2, PHI),
            calls,
        ),
        "motor_torques": pair(
            lambda: motor_torques_numpy(*theta, 0.1, 0.2, PHI),
            lambda: dauj.motor_torques(*theta, 0.1, 0.2, PHI),
            calls,
        ),
        "joint_state_now_us": per_call_us(lambda: wrist_core.joint_state(m1, m3), calls),
        "max_difference_old_new": agreement(),
    }
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
