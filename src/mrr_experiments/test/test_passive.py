import numpy as np
import pytest
from mrr_experiments.friction_experiment import (
    MODULE_BENCH,
    FrictionBench,
    run_closed_loop,
)
from mrr_joint_driver.exceptions import DriverError, UnknownStrategy
from mrr_joint_driver.passive import STRATEGIES, PassiveCompensator, PassiveTuning
from mrr_sim.joint_friction import MODULE_FRICTION, JointFriction

# Stated bounds (also in the report): a compensated joint at rest moves less than REST_BOUND;
# moved and released, it stops within STOP_TIME and coasts less than COAST_BOUND.
REST_BOUND = 1e-3  # rad
STOP_TIME = 4.0  # s
COAST_BOUND = 0.5  # rad, released at 0.5 rad/s


def make(module, strategy, nominal, seed, trend=1):
    rng = np.random.default_rng(seed)
    bench = FrictionBench(
        JointFriction(MODULE_FRICTION[module], rng=rng), MODULE_BENCH[module], rng=rng
    )
    comp = PassiveCompensator(
        nominal, strategy=strategy, max_torque=MODULE_BENCH[module].rated_torque
    )
    comp.set_trend(trend)
    comp.reset(bench.position, bench.velocity, bench.measured_torque())
    return bench, comp


def nominals(module):
    truth = MODULE_FRICTION[module]
    # All parameters 15 % high: the case that would run away if the margins were wrong.
    return [truth.scaled(15.0), truth.scaled(15.0, np.random.default_rng(4)), truth]


@pytest.mark.parametrize("module", ["large", "mrr2"])
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_no_runaway_at_rest(module, strategy):
    for i, nominal in enumerate(nominals(module)):
        bench, comp = make(module, strategy, nominal, seed=10 + i)
        start = bench.position
        run_closed_loop(bench, comp, lambda _t: 0.0, 3.0)
        assert abs(bench.position - start) < REST_BOUND, (strategy, i)


@pytest.mark.parametrize("module", ["large", "mrr2"])
@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("direction", [1, -1])
def test_moved_and_released_comes_to_rest(module, strategy, direction):
    truth = MODULE_FRICTION[module]
    push = direction * 0.35 * max(truth.positive.static, truth.negative.static)
    for i, nominal in enumerate(nominals(module)):
        bench, comp = make(module, strategy, nominal, seed=20 + i, trend=direction)
        # Push until the joint moves at 0.5 rad/s (a hand guiding it), then let go.
        run_closed_loop(bench, comp, lambda _t: push, 2.0, stop=lambda b: abs(b.velocity) > 0.5)
        assert 0.5 < direction * bench.velocity < 1.5  # it was really moving
        released_at = bench.position
        trace = []
        run_closed_loop(bench, comp, lambda _t: 0.0, STOP_TIME + 2.0, record=trace)
        stop_index = int(STOP_TIME / bench.dt)
        late = np.array([row[1] for row in trace[stop_index:]])
        assert np.ptp(late) < 1e-4, (strategy, i)  # at rest after STOP_TIME, no oscillation/drift
        assert all(row[2] == 0.0 for row in trace[stop_index:])
        assert abs(bench.position - released_at) < COAST_BOUND


def test_gravity_feedforward_holds_a_loaded_joint():
    truth = MODULE_FRICTION["mrr2"]
    gravity = -1.5 * truth.negative.static  # more than friction can hold
    for strategy in STRATEGIES:
        rng = np.random.default_rng(3)
        bench = FrictionBench(JointFriction(truth, rng=rng), MODULE_BENCH["mrr2"], rng=rng)
        comp = PassiveCompensator(truth.scaled(15.0), strategy=strategy, max_torque=40.0)
        comp.reset(0.0, 0.0, -gravity, applied_torque=-gravity)
        run_closed_loop(bench, comp, lambda _t: gravity, 3.0, feedforward=-gravity)
        assert abs(bench.position) < REST_BOUND, strategy
        # Without the feed-forward the same joint sags.
    bench = FrictionBench(JointFriction(truth), MODULE_BENCH["mrr2"])
    comp = PassiveCompensator(truth, strategy="model", max_torque=40.0)
    run_closed_loop(bench, comp, lambda _t: gravity, 1.0, feedforward=0.0)
    assert bench.position < -0.05


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_bumpless_entry_and_strategy_switch(strategy):
    truth = MODULE_FRICTION["large"]
    comp = PassiveCompensator(truth.scaled(15.0), strategy=strategy)
    comp.set_trend(1)
    held = 12.3  # torque the position loop applied before entry, N·m
    comp.reset(0.5, 0.0, held, applied_torque=held)
    commands = [comp.update(0.5, 0.0, held, 0.0, 0.004) for _ in range(60)]
    assert commands[0] == pytest.approx(held, abs=0.05 * abs(held))
    steps = np.abs(np.diff([held, *commands]))
    # The blend spreads any difference over entry_blend_time (25 cycles): no cycle jumps by more
    # than a fifth of the total change.
    total = abs(commands[-1] - held) + 1e-9
    assert steps.max() <= 0.2 * total + 1e-6
    # Exit: the last command is what the next mode starts from.
    assert comp.last_command == commands[-1]
    other = next(s for s in STRATEGIES if s != strategy)
    before = comp.last_command
    comp.set_strategy(other)
    after = comp.update(0.5, 0.0, held, 0.0, 0.004)
    assert abs(after - before) <= 0.2 * (abs(before) + 1.0)


def test_exit_and_reentry_continuous_on_the_plant():
    """PASSIVE -> TORQUE (hold last command) -> PASSIVE: the motor torque never steps."""
    truth = MODULE_FRICTION["mrr2"]
    bench = FrictionBench(JointFriction(truth), MODULE_BENCH["mrr2"])
    comp = PassiveCompensator(truth, strategy="torque_feedback")
    comp.reset(0.0, 0.0, 0.0)
    trace = []
    run_closed_loop(bench, comp, lambda t: 4.0 * t, 2.0, record=trace)  # PASSIVE, pushed
    torque_mode = comp.last_command
    bench.torque_command = torque_mode  # TORQUE mode starts from the torque applied
    for _ in range(200):
        bench.step()
    comp.reset(bench.position, bench.velocity, bench.measured_torque(), applied_torque=torque_mode)
    first = comp.update(bench.position, bench.velocity, bench.measured_torque(), 0.0, 0.004)
    # The first cycle moves less than 1 % of the way toward the law (smooth blend).
    assert first == pytest.approx(torque_mode, abs=0.01 * abs(torque_mode) + 0.05)


def test_errors():
    truth = MODULE_FRICTION["mrr2"]
    with pytest.raises(UnknownStrategy, match="torque_feedback"):
        PassiveCompensator(truth, strategy="magic")
    comp = PassiveCompensator(truth)
    with pytest.raises(DriverError):
        comp.set_strategy("clutch")
    with pytest.raises(ValueError, match="trend"):
        comp.set_trend(2)
    with pytest.raises(ValueError, match="dt"):
        comp.update(0.0, 0.0, 0.0, 0.0, 0.0)
    assert PassiveTuning.for_uncertainty(15.0).trend_fraction == pytest.approx(0.98 / 1.15)
