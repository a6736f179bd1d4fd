"""The friction experiment's real path: driver core -> DBC frames -> module firmware -> plant."""

import math

import numpy as np
import pytest
from mrr_experiments.friction_experiment import (
    MODULE_BENCH,
    ExperimentConfig,
    ModuleBenchSpec,
    module_bench,
    run_experiment,
)
from mrr_joint_driver.driver_core import DRIVER_STRATEGIES, LOOP_STRATEGY
from mrr_joint_driver.friction_identification import identify_friction
from mrr_joint_driver.passive import PassiveTuning
from mrr_protocol.codec import Mode
from mrr_sim.joint_friction import MODULE_FRICTION, JointFriction

REST_BOUND = 1e-3  # rad, as test_passive
STOP_TIME = 4.0  # s
COAST_BOUND = 0.5  # rad


def bench(module, nominal, seed, position=0.4, torque_loop=False):
    rng = np.random.default_rng(seed)
    return module_bench(
        module,
        JointFriction(MODULE_FRICTION[module], rng=rng),
        nominal,
        rng=rng,
        position=position,
        torque_loop=torque_loop,
    )


def test_passive_runs_on_the_firmware_torque_mode_through_frames():
    truth = MODULE_FRICTION["mrr2"]
    b = bench("mrr2", truth.scaled(15.0), seed=1)
    assert b.core.connected and b.core.config_status == "ok"
    b.passive_mode("model")
    rx_before = b.firmware.counters.rx_frames
    b.run(0.2, lambda t: 5.0 * t)
    assert b.core.mode is Mode.PASSIVE
    assert b.firmware.mode is Mode.TORQUE  # PASSIVE is the driver's, on TORQUE
    # 250 Hz of commands against the 1 kHz firmware: 50 COMMAND frames in 0.2 s.
    assert b.firmware.counters.rx_frames - rx_before == pytest.approx(50, abs=1)
    # The driver's view is the decoded STATE: an encoder count (to the frame's 1 µrad LSB) ...
    counts = b.measured_position / b.encoder_resolution
    assert abs(counts - round(counts)) * b.encoder_resolution <= 0.5e-6 + 1e-12
    # ... and a noisy torque sensor.
    assert b.sensed_torque != pytest.approx(-b.external_torque, abs=1e-6)


@pytest.mark.parametrize("module", ["large", "mrr2"])
@pytest.mark.parametrize("strategy", DRIVER_STRATEGIES)
@pytest.mark.parametrize("direction", [1, -1])
def test_no_runaway_and_come_to_rest_through_the_firmware(module, strategy, direction):
    truth = MODULE_FRICTION[module]
    # Every parameter 15 % high: the nominal model that would run away with wrong margins.
    loop = strategy == LOOP_STRATEGY  # the module's torque loop: no friction model at all
    b = bench(module, truth.scaled(15.0), seed=30 + direction, torque_loop=loop)
    b.passive_mode(strategy, trend=direction)
    start = b.position
    b.run(1.5)
    assert abs(b.position - start) < REST_BOUND
    # At rest the firmware's velocity estimate of a still encoder reports exactly 0 in STATE,
    # so the compensator's "at rest" test (|v| < rest_velocity) holds.
    assert b.measured_velocity == 0.0
    push = direction * 0.35 * max(truth.positive.static, truth.negative.static)
    b.run(2.0, lambda _t: push, stop=lambda x: abs(x.velocity) > 0.5)
    assert 0.5 < direction * b.velocity < 1.5
    released_at = b.position
    trace = []
    b.run(STOP_TIME + 1.0, record=trace)
    late = trace[int(STOP_TIME / b.dt) :]
    assert all(row[2] == 0.0 for row in late)  # stuck for good: no oscillation, no drift
    assert np.ptp([row[1] for row in late]) == 0.0
    assert abs(b.position - released_at) < COAST_BOUND
    assert b.measured_velocity == 0.0


@pytest.mark.parametrize("module", ["large", "mrr2"])
def test_identification_through_the_firmware_round_trip(module):
    truth = MODULE_FRICTION[module]
    spec = ModuleBenchSpec(**{**MODULE_BENCH[module].__dict__, "sensor_noise": 0.0})
    b = module_bench(module, JointFriction(truth), truth.scaled(15.0), spec=spec)  # noise-free
    result = identify_friction(b, ripple_periods_per_rev=truth.ripple_periods_per_rev)
    assert b.core.mode is Mode.TORQUE  # the sweep ran in the driver's TORQUE mode
    for direction in ("positive", "negative"):
        found, real = getattr(result.params, direction), getattr(truth, direction)
        for name in ("coulomb", "static", "stribeck_velocity", "viscous"):
            assert getattr(found, name) == pytest.approx(getattr(real, name), rel=0.10), name
    experiment = run_experiment(
        ExperimentConfig(
            module=module,
            seed=6,
            trials=1,
            nominal=result.params,
            tuning=PassiveTuning.for_uncertainty(2.0),
        )
    )
    for direction in ("positive", "negative"):
        assert experiment.reduction_pct("trend", direction) >= 79.0
        assert experiment.reduction_pct("model", direction) >= 85.0
        assert experiment.reduction_pct("torque_feedback", direction) >= 95.0
        # the module's torque loop needs no model, and does as well as the best host one
        assert experiment.reduction_pct(LOOP_STRATEGY, direction) >= 95.0


def test_experiment_json_names_the_physics_path():
    doc = run_experiment(
        ExperimentConfig(module="mrr2", seed=2, trials=1, strategies=("none", "model"))
    ).to_json()
    assert "module firmware" in doc["settings"]["physics_path"]
    assert math.isfinite(doc["results"][0]["torque_nm"])
