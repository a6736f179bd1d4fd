"""Cost of the supervisor core's per-cycle calls on this machine; prints JSON.

Run from the repository root, with the description and this package on the path::

    PYTHONPATH=src/mrr_supervisor:urdf .venv/bin/python src/mrr_supervisor/benchmarks/bench_core.py
"""

from __future__ import annotations

import json
import time

import mrr_description
import numpy as np
from mrr_supervisor.force_control import ForceController, default_damping, door_pull_wrench
from mrr_supervisor.ik import IkOptions, solve_ik
from mrr_supervisor.model import ArmModel


def per_call_us(fn, n: int = 2000) -> float:
    """Median of five timings of ``n`` calls, microseconds per call."""
    runs = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(n):
            fn()
        runs.append((time.perf_counter() - start) / n * 1e6)
    return float(np.median(runs))


def main() -> None:
    """Time the calls one control cycle makes."""
    arm = ArmModel(mrr_description.load(assembly="thesis_arm"))
    q = np.array([0.0, -1.0, 0.7, 0.0, 0.3, 0.0])
    qdot = np.full(6, 0.01)
    controller = ForceController(arm, default_damping(arm, q))
    wrench = door_pull_wrench(30.0)
    target = arm.tool_pose(q + 0.002)
    options = IkOptions(max_iterations=15, restarts=0)
    print(
        json.dumps(
            {
                "evaluate_us": per_call_us(lambda: arm.evaluate(q)),
                "force_law_us": per_call_us(lambda: controller.compute(q, qdot, wrench)),
                "ik_warm_start_us": per_call_us(lambda: solve_ik(arm, target, q, options), 300),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
