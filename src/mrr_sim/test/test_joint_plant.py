"""Standalone 1-DoF joint dynamics (contract: (J_m + J_l) q̈ = τ_m − τ_f + τ_ext)."""

from __future__ import annotations

import pytest
from mrr_sim.joint_friction import JointFriction, module_friction
from mrr_sim.joint_plant import JointPlant


def test_constant_torque_without_friction_is_uniform_acceleration():
    plant = JointPlant(0.2, 0.8)
    plant.apply(2.0, brake_engaged=False)
    for _ in range(1000):
        plant.step(0.001)
    acceleration = 2.0 / 1.0
    assert plant.velocity == pytest.approx(acceleration * 1.0, rel=1e-9)
    assert plant.position == pytest.approx(0.5 * acceleration * 1.0**2, rel=2e-3)
    # sensor: tau_s = tau_m - tau_f - J_m qdd = 2 - 0 - 0.2 * 2
    assert plant.measure().output_torque == pytest.approx(2.0 - 0.2 * acceleration)


def test_stuck_joint_sensor_reads_minus_external_torque():
    plant = JointPlant(0.05, 0.3, JointFriction(module_friction("mrr2")), external_torque=-9.0)
    plant.apply(0.0, brake_engaged=False)
    for _ in range(100):
        plant.step(0.001)
    assert plant.velocity == 0.0
    assert plant.measure().output_torque == pytest.approx(9.0)


def test_brake_holds_against_torque_and_hard_stops_clamp():
    plant = JointPlant(0.05, 0.3, external_torque=lambda q, t: 30.0, hard_stop_max=0.01)
    plant.apply(0.0, brake_engaged=True)
    plant.step(0.001)
    assert plant.position == 0.0
    plant.apply(0.0, brake_engaged=False)
    for _ in range(500):
        plant.step(0.001)
    assert plant.position == 0.01
    assert plant.velocity == 0.0


def test_bad_arguments():
    with pytest.raises(ValueError, match="inertias"):
        JointPlant(0.0, 0.0)
    plant = JointPlant(0.1, 0.1)
    with pytest.raises(ValueError, match="finite"):
        plant.apply(float("nan"), brake_engaged=False)
    with pytest.raises(ValueError, match="positive"):
        plant.step(0.0)
