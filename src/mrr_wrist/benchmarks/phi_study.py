#!/usr/bin/env python3
"""Conditioning of the DAUJ over the +-30 deg workspace versus phi; prints JSON.

The figures behind the choice of ``mrr_wrist.dauj.DEFAULT_PHI``: for each inclination angle,
the condition number of J2 J1 at the workspace corners (the hardest poses), the worst one on
the ring beta = 15 deg (nearer the straight wrist, where it grows like 1/beta whatever phi is),
the margin in beta between the corners and the boundary singularity beta = 2 phi, and the
phi at which the corners are exactly isotropic.

Run: ``PYTHONPATH=src/mrr_wrist .venv/bin/python src/mrr_wrist/benchmarks/phi_study.py``
"""

from __future__ import annotations

import json
import math

import numpy as np

from mrr_wrist import dauj


def corner_condition(phi: float) -> float:
    """Condition number of J2 J1 at the (+30, +30) deg corner (all four are alike)."""
    limit = dauj.PITCH_YAW_LIMIT
    return dauj.condition_number(*dauj.inverse(limit, limit, phi), phi)


def ring_condition(phi: float, beta: float = math.radians(15.0), samples: int = 360) -> float:
    """Worst condition number of J2 J1 on the cone of tilt ``beta`` (inside the box)."""
    worst = 0.0
    for alpha in np.linspace(-math.pi, math.pi, samples, endpoint=False):
        theta = dauj.ab_to_motor(float(alpha), beta, phi)
        worst = max(worst, dauj.condition_number(*theta, phi))
    return worst


def isotropic_phi() -> float:
    """Phi at which the corner condition number is 1, by golden-section search, rad."""
    low, high = dauj.minimum_phi() + 1e-6, math.radians(35.0)
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(80):
        a = high - ratio * (high - low)
        b = low + ratio * (high - low)
        if corner_condition(a) < corner_condition(b):
            high = b
        else:
            low = a
    return 0.5 * (low + high)


def main() -> None:
    """Print the study as JSON."""
    limit = dauj.PITCH_YAW_LIMIT
    beta_corner = math.atan(math.sqrt(2.0) * math.tan(limit))
    rows = []
    for phi_deg in (19.62, 20.0, 21.0, 22.5, 24.0, 25.0, 27.5, 30.0, 35.0):
        phi = math.radians(phi_deg)
        rows.append(
            {
                "phi_deg": phi_deg,
                "corner_condition": round(corner_condition(phi), 4),
                "ring15_worst_condition": round(ring_condition(phi), 4),
                "boundary_margin_deg": round(math.degrees(2 * phi - beta_corner), 3),
            }
        )
    print(
        json.dumps(
            {
                "minimum_phi_deg": round(math.degrees(dauj.minimum_phi()), 4),
                "isotropic_corner_phi_deg": round(math.degrees(isotropic_phi()), 3),
                "default_phi_deg": round(math.degrees(dauj.DEFAULT_PHI), 3),
                "rows": rows,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
