import pytest
from mrr_experiments.friction_experiment import (
    THESIS_REFERENCE,
    ExperimentConfig,
    ExperimentError,
    format_table,
    run_experiment,
)


@pytest.fixture(scope="module")
def large_seed1():
    return run_experiment(ExperimentConfig(module="large", seed=1, trials=2))


def test_json_shape(large_seed1):
    doc = large_seed1.to_json()
    assert doc["module"] == "large" and doc["mismatch_pct"] == 15.0 and doc["seed"] == 1
    keys = {(r["strategy"], r["direction"]) for r in doc["results"]}
    assert keys == {
        (s, d)
        for s in ("none", "trend", "model", "torque_feedback", "torque_loop")
        for d in ("positive", "negative")
    }
    for r in doc["results"]:
        assert isinstance(r["torque_nm"], float)
        if r["strategy"] == "none":
            assert r["reduction_pct"] == 0.0
    assert "Torque without compensation" in format_table(large_seed1)


@pytest.mark.parametrize("module", ["large", "mrr2"])
def test_uncompensated_matches_thesis_and_feedback_target(module):
    result = run_experiment(ExperimentConfig(module=module, seed=3, trials=2))
    for direction in ("positive", "negative"):
        reference = THESIS_REFERENCE[module]["none"][direction]
        assert result.mean_torque("none", direction) == pytest.approx(reference, rel=0.03)
        assert result.reduction_pct("torque_feedback", direction) >= 95.0
        assert result.reduction_pct("torque_loop", direction) >= 95.0
        for strategy in ("trend", "model"):
            assert 0.0 < result.reduction_pct(strategy, direction) < 100.0


def test_output_changes_with_seed_and_mismatch(large_seed1):
    other_seed = run_experiment(ExperimentConfig(module="large", seed=2, trials=2))
    other_mismatch = run_experiment(
        ExperimentConfig(module="large", seed=1, mismatch_pct=5.0, trials=2)
    )
    base = [r["torque_nm"] for r in large_seed1.to_json()["results"]]
    assert base != [r["torque_nm"] for r in other_seed.to_json()["results"]]
    assert base != [r["torque_nm"] for r in other_mismatch.to_json()["results"]]
    assert large_seed1.nominal != other_mismatch.nominal
    # Same inputs, same numbers (seeded).
    again = run_experiment(ExperimentConfig(module="large", seed=1, trials=2))
    assert base == [r["torque_nm"] for r in again.to_json()["results"]]


def test_bad_settings():
    with pytest.raises(ExperimentError, match="mrr2"):
        run_experiment(ExperimentConfig(module="huge"))
    with pytest.raises(ExperimentError, match="mismatch"):
        run_experiment(ExperimentConfig(mismatch_pct=120.0))
