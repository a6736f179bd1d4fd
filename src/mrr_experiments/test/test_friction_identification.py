import pytest
from mrr_experiments.friction_experiment import (
    MODULE_BENCH,
    ExperimentConfig,
    FrictionBench,
    ModuleBenchSpec,
    run_experiment,
)
from mrr_joint_driver.friction_identification import (
    IdentificationError,
    identify_friction,
    load_params_yaml,
    write_params_yaml,
)
from mrr_joint_driver.passive import PassiveTuning
from mrr_sim.joint_friction import MODULE_FRICTION, JointFriction


@pytest.mark.parametrize("module", ["large", "mrr2"])
def test_identification_round_trip(module, tmp_path):
    truth = MODULE_FRICTION[module]
    spec = ModuleBenchSpec(**{**MODULE_BENCH[module].__dict__, "sensor_noise": 0.0})
    bench = FrictionBench(JointFriction(truth), spec)  # noise-free emulator
    result = identify_friction(bench, ripple_periods_per_rev=truth.ripple_periods_per_rev)
    for direction in ("positive", "negative"):
        found, real = getattr(result.params, direction), getattr(truth, direction)
        for name in ("coulomb", "static", "stribeck_velocity", "viscous"):
            assert getattr(found, name) == pytest.approx(getattr(real, name), rel=0.10), name
    path = tmp_path / "friction.yaml"
    write_params_yaml(result, path, module=module)
    loaded = load_params_yaml(path)
    assert loaded == result.params
    # The identified model as the driver's nominal model: reduction with every strategy.
    experiment = run_experiment(
        ExperimentConfig(
            module=module,
            seed=5,
            trials=2,
            nominal=loaded,
            tuning=PassiveTuning.for_uncertainty(2.0),
        )
    )
    for direction in ("positive", "negative"):
        assert experiment.reduction_pct("trend", direction) >= 79.0
        assert experiment.reduction_pct("model", direction) >= 85.0
        assert experiment.reduction_pct("torque_feedback", direction) >= 95.0


def test_load_errors(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("friction: {positive: {coulomb: 1.0}}\n")
    with pytest.raises(IdentificationError, match="invalid"):
        load_params_yaml(bad)
    with pytest.raises(IdentificationError, match="cannot read"):
        load_params_yaml(tmp_path / "missing.yaml")
