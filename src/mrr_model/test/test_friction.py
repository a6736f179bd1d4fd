import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mrr_model.friction import (
    DirectionalFriction,
    FrictionParams,
    FrictionParamsError,
    coulomb_viscous,
    kinetic_friction,
)

PARAMS = FrictionParams(
    positive=DirectionalFriction(coulomb=10.0, static=12.0, stribeck_velocity=0.02, viscous=2.0),
    negative=DirectionalFriction(coulomb=8.0, static=11.0, stribeck_velocity=0.03, viscous=1.0),
    ripple_amplitude=0.5,
    ripple_periods_per_rev=4.0,
    drift_rate=0.01,
)


@given(st.floats(min_value=-5.0, max_value=5.0, allow_nan=False))
def test_kinetic_friction_opposes_velocity(v):
    f = kinetic_friction(PARAMS, v, position=0.3, time=2.0)
    if v == 0.0:
        assert f == 0.0
    else:
        assert math.copysign(1.0, f) == math.copysign(1.0, v)


def test_stribeck_limits_follow_eq_2_3():
    p = FrictionParams(positive=PARAMS.positive, negative=PARAMS.negative)
    # v -> 0+: static level; large v: Coulomb + viscous (eq. (2-1)).
    assert kinetic_friction(p, 1e-9) == pytest.approx(12.0)
    assert kinetic_friction(p, -1e-9) == pytest.approx(-11.0)
    assert kinetic_friction(p, 2.0) == pytest.approx(coulomb_viscous(10.0, 2.0, 2.0))
    assert kinetic_friction(p, -2.0) == pytest.approx(coulomb_viscous(8.0, 1.0, -2.0))
    # Stribeck dip: between f_c and f_s at v = f_t.
    mid = kinetic_friction(p, 0.02)
    assert 10.0 < mid - 2.0 * 0.02 < 12.0


def test_ripple_and_drift():
    quarter = math.pi / 2 / 4.0  # sin(4 q) = 1
    base = FrictionParams(positive=PARAMS.positive, negative=PARAMS.negative)
    assert PARAMS.breakaway(1, quarter, 0.0) == pytest.approx(base.breakaway(1) + 0.5)
    assert PARAMS.breakaway(1, 0.0, 10.0) == pytest.approx(base.breakaway(1) * 1.1)


@settings(max_examples=30)
@given(st.integers(min_value=0, max_value=2**31), st.floats(min_value=0.0, max_value=50.0))
def test_roundtrip_and_mismatch_is_exact(seed, pct):
    scaled = PARAMS.scaled(pct, np.random.default_rng(seed))
    assert FrictionParams.from_dict(scaled.to_dict()) == scaled
    for name in ("positive", "negative"):
        a, b = getattr(PARAMS, name), getattr(scaled, name)
        for field in ("coulomb", "stribeck_velocity", "viscous"):
            ratio = getattr(b, field) / getattr(a, field)
            assert abs(ratio - 1.0) == pytest.approx(pct / 100.0, abs=1e-9)
        assert b.static >= b.coulomb


def test_mismatch_depends_on_seed():
    a = PARAMS.scaled(15.0, np.random.default_rng(1))
    b = PARAMS.scaled(15.0, np.random.default_rng(2))
    assert a != b
    assert PARAMS.scaled(15.0).positive.coulomb == pytest.approx(11.5)


def test_invalid_parameters_explain():
    with pytest.raises(FrictionParamsError, match="below Coulomb"):
        DirectionalFriction(coulomb=5.0, static=4.0, stribeck_velocity=0.1, viscous=0.0)
    with pytest.raises(FrictionParamsError, match="stribeck_velocity"):
        DirectionalFriction(coulomb=1.0, static=2.0, stribeck_velocity=0.0, viscous=0.0)
    with pytest.raises(FrictionParamsError, match="unknown"):
        FrictionParams.from_dict({**PARAMS.to_dict(), "bogus": 1.0})
    with pytest.raises(FrictionParamsError, match="malformed"):
        FrictionParams.from_dict({"positive": PARAMS.to_dict()["positive"]})
