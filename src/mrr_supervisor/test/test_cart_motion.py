"""The cart's relative move as a velocity profile (mrr_supervisor.cart_motion)."""

from __future__ import annotations

import itertools
import math

import pytest
from mrr_supervisor.cart_motion import CartMotion
from mrr_supervisor.exceptions import ConfigError

DT = 1e-3


def _integrate(motion: CartMotion) -> tuple[float, float, float, list]:
    """Base displacement (translation in the start axes, then the turn) and the samples."""
    x = y = yaw = 0.0
    samples = []
    t = motion.start
    while t < motion.start + motion.duration + 0.1:
        v = motion.velocity(t)
        samples.append(v)
        x, y, yaw = x + v.vx * DT, y + v.vy * DT, yaw + v.wz * DT
        t += DT
    return x, y, yaw, samples


@pytest.mark.parametrize(("acceleration", "yaw_acceleration"), [(0.0, 0.0), (0.25, 0.5)])
def test_a_move_integrates_to_its_translation_then_its_turn(acceleration, yaw_acceleration):
    motion = CartMotion(
        0.15, -0.06, math.radians(-12.0), 0.1, 0.2, 2.0, acceleration, yaw_acceleration
    )
    x, y, yaw, samples = _integrate(motion)
    assert (x, y) == pytest.approx((0.15, -0.06), abs=2e-4)
    assert yaw == pytest.approx(math.radians(-12.0), abs=2e-3)
    # the translation comes first, then the turn; never both
    assert all(not (abs(v.vx) + abs(v.vy) > 0.0 and v.wz != 0.0) for v in samples)
    assert motion.velocity(motion.start + motion.duration).is_zero


def test_the_ramps_bound_the_acceleration_and_a_short_phase_is_a_triangle():
    a, alpha = 0.25, 0.5
    motion = CartMotion(0.15, 0.0, math.radians(-12.0), 0.1, 0.2, 0.0, a, alpha)
    _, _, _, samples = _integrate(motion)
    for before, after in itertools.pairwise(samples):
        assert abs(after.vx - before.vx) <= a * DT + 1e-9
        assert abs(after.wz - before.wz) <= alpha * DT + 1e-9
    assert max(abs(v.vx) for v in samples) == pytest.approx(0.1, abs=1e-9)
    assert max(abs(v.wz) for v in samples) == pytest.approx(0.2, abs=1e-9)
    # 3 deg at 0.5 rad/s² cannot reach 0.2 rad/s: a triangle peaking at sqrt(alpha * angle)
    short = CartMotion(0.0, 0.0, math.radians(3.0), 0.1, 0.2, 0.0, a, alpha)
    _, _, yaw, turn = _integrate(short)
    peak = max(abs(v.wz) for v in turn)
    assert peak == pytest.approx(math.sqrt(alpha * math.radians(3.0)), rel=0.01)
    assert peak < 0.2 and yaw == pytest.approx(math.radians(3.0), abs=2e-3)
    # the ramps cost time: the step profile's duration plus one ramp per trapezoid
    step = CartMotion(0.15, 0.0, math.radians(-12.0), 0.1, 0.2, 0.0)
    assert motion.duration > step.duration


def test_a_negative_acceleration_is_refused():
    with pytest.raises(ConfigError, match="accelerations must be >= 0"):
        CartMotion(0.1, 0.0, 0.0, 0.1, 0.2, 0.0, -1.0)
