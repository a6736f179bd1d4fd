import pytest
from mrr_sim.joint_friction import (
    MODULE_FRICTION,
    JointFriction,
    UnknownModuleType,
    module_friction,
)

J = 1.0
DT = 1e-3


def breakaway_by_ramp(params, direction, rate=5.0):
    """Ramp the drive torque from rest (slow-ramp experiment, no compensation)."""
    f = JointFriction(params)
    torque = 0.0
    while torque < 100.0:
        torque += rate * DT
        v, _ = f.step(0.0, 0.0, 0.0, direction * torque, J, DT)
        if v != 0.0:
            return torque
    raise AssertionError("never broke away")


@pytest.mark.parametrize(
    ("module", "positive", "negative"), [("large", 36.3, 36.2), ("mrr2", 15.0, 19.6)]
)
def test_module_types_reproduce_thesis_backdrive(module, positive, negative):
    params = MODULE_FRICTION[module]
    assert breakaway_by_ramp(params, +1) == pytest.approx(positive, abs=0.02)
    assert breakaway_by_ramp(params, -1) == pytest.approx(negative, abs=0.02)


def test_stuck_joint_balances_drive_torque():
    f = JointFriction(MODULE_FRICTION["mrr2"])
    v, tau_f = f.step(0.0, 0.0, 0.0, 10.0, J, DT)
    assert v == 0.0
    assert tau_f == 10.0


def test_decelerating_joint_sticks_instead_of_reversing():
    f = JointFriction(MODULE_FRICTION["mrr2"])
    v = 0.01
    for _ in range(1000):
        old = v
        v, tau_f = f.step(v, 0.0, 0.0, 0.0, J, DT)
        assert v >= 0.0
        assert J * (v - old) / DT == pytest.approx(0.0 - tau_f)
    assert v == 0.0


def test_scatter_changes_breakaway_with_seed():
    import numpy as np

    p = MODULE_FRICTION["large"]
    a = JointFriction(p, rng=np.random.default_rng(1)).breakaway(1, 0.0, 0.0)
    b = JointFriction(p, rng=np.random.default_rng(2)).breakaway(1, 0.0, 0.0)
    assert a != b
    assert a == pytest.approx(36.3, rel=0.05)


def test_unknown_module():
    with pytest.raises(UnknownModuleType, match="large"):
        module_friction("tiny")
