"""The registry of the door task's pull strategies, and what each declares for the pull."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mrr_protocol.codec import Mode
from mrr_supervisor.door_strategies import (
    STRATEGIES,
    AdaptivePull,
    ForcePull,
    MultimodePull,
    PositionPull,
    PullStrategy,
    strategy_class,
)
from mrr_supervisor.door_task import (
    DoorGoal,
    DoorTask,
    DoorTaskConfig,
    Stage,
    Strategy,
    stage_modes,
)
from mrr_supervisor.exceptions import ConfigError, UnknownStrategy

NAMES = ["waist", "shoulder", "elbow", "wrist_yaw", "wrist_pitch", "gripper_roll"]


def test_every_strategy_of_the_goal_has_one_class() -> None:
    assert set(STRATEGIES) == {s.value for s in Strategy}
    assert {
        "force": ForcePull,
        "multimode": MultimodePull,
        "position": PositionPull,
        "adaptive": AdaptivePull,
    } == STRATEGIES
    for name, cls in STRATEGIES.items():
        assert issubclass(cls, PullStrategy) and cls.name == name
        assert strategy_class(name) is cls


def test_an_unknown_strategy_name_lists_the_known_ones() -> None:
    with pytest.raises(UnknownStrategy) as err:
        strategy_class("impedance")
    message = str(err.value)
    assert "unknown strategy 'impedance'" in message
    assert "one of adaptive, force, multimode, position" in message
    assert err.value.known == ["adaptive", "force", "multimode", "position"]
    assert isinstance(err.value, ConfigError)  # the supervisor rejects the goal with it


def test_each_strategy_declares_the_pull_modes_stage_modes_uses() -> None:
    assert set(ForcePull.pull_modes(NAMES, "").values()) == {Mode.TORQUE}
    assert set(AdaptivePull.pull_modes(NAMES, "").values()) == {Mode.TORQUE}
    assert set(PositionPull.pull_modes(NAMES, "").values()) == {Mode.POSITION}
    multimode = MultimodePull.pull_modes(NAMES, "elbow")
    assert multimode.pop("elbow") is Mode.POSITION
    assert set(multimode.values()) == {Mode.PASSIVE}
    for strategy in Strategy:
        cls = STRATEGIES[strategy.value]
        assert stage_modes(strategy, Stage.PULL, NAMES, "elbow") == cls.pull_modes(NAMES, "elbow")


def test_goal_checks_belong_to_the_strategy() -> None:
    pose = np.eye(4)
    PositionPull.check_goal(DoorGoal(knob_pose=pose, radius_estimate=0.8))
    with pytest.raises(ConfigError, match="radius_estimate > 0"):
        PositionPull.check_goal(DoorGoal(knob_pose=pose))
    MultimodePull.check_goal(DoorGoal(knob_pose=pose, active_joint="elbow"))
    for cls in (ForcePull, PositionPull, AdaptivePull):
        with pytest.raises(ConfigError, match=f"only for the multimode strategy \\({cls.name}\\)"):
            cls.check_goal(DoorGoal(knob_pose=pose, active_joint="elbow", radius_estimate=0.8))


def test_the_task_pulls_through_the_strategy_of_its_goal() -> None:
    import mrr_description
    from mrr_supervisor.model import ArmModel

    model = ArmModel(mrr_description.get_assembly("thesis_arm").urdf())
    goal = DoorGoal(knob_pose=np.eye(4), strategy=Strategy.MULTIMODE)
    task = DoorTask(model, goal)
    assert isinstance(task._strategy, MultimodePull)
    assert task._strategy.active_joint == task.active_joint == "shoulder"


def _adaptive_at_rest(goal: DoorGoal, config: DoorTaskConfig):
    """An adaptive pull set up on the thesis arm at rest in a reaching posture, and its sample."""
    import mrr_description
    from mrr_supervisor.model import ArmModel

    model = ArmModel(mrr_description.get_assembly("thesis_arm").urdf())
    strategy = AdaptivePull(model, goal, config)
    q = np.array([0.0, -1.0, 0.7, 0.0, 0.3, 0.0])
    sample = model.evaluate(q)
    strategy.begin(sample, 0.0, q)
    return strategy, sample


def test_the_adaptive_radial_loop_drives_the_measured_radial_force_to_zero() -> None:
    """The torque sensors read what is commanded plus a 5 N push across the tangent (say, the
    arm's unmodelled dynamics): the loop takes it out within its 1/k_r time constants, and the
    pull along the tangent stays the goal's force. The arm does not move, so the tangent
    estimate stays the door's normal at the grasp."""
    config = DoorTaskConfig(force_ramp_time=0.0, adaptive_radial_gain=5.0)
    strategy, sample = _adaptive_at_rest(DoorGoal(knob_pose=np.eye(4), pull_force=30.0), config)
    R = sample.tool_pose[:3, :3]
    tangent = strategy.tangent.copy()
    radial = np.cross([0.0, 0.0, 1.0], tangent)
    push = np.zeros(6)
    push[:3] = R.T @ (5.0 * radial)
    measured = push.copy()
    history = []
    for k in range(500):  # 2 s at 250 Hz
        out = strategy.command(
            sample, np.zeros(6), k * 0.004, k * 0.004, None, wrench_estimate=measured
        )
        assert out.wrench is not None and out.task_torque is not None
        measured = out.wrench + push
        applied = R @ measured[:3]
        history.append((float(applied @ radial), float(applied @ tangent)))
    np.testing.assert_allclose(strategy.tangent, tangent, atol=1e-9)
    assert history[0][0] == pytest.approx(5.0, abs=0.2)
    assert abs(history[-1][0]) < 0.05  # 2 s is 10 time constants
    assert strategy.radial_force == pytest.approx(-5.0, abs=0.05)
    assert history[-1][1] == pytest.approx(30.0, abs=1e-6)


def test_the_adaptive_estimate_learns_only_from_motion_along_the_pull_and_turns_boundedly() -> None:
    """A knob moving back against the pull teaches nothing; a 20 ms radial jerk of 0.3 m/s
    (the tool bouncing in the grip) turns the estimate by at most the rate limit times its
    length; a steady motion 10 deg off the estimate is learnt."""
    from mrr_supervisor.door_strategies import ADAPTIVE_MAX_TURN_RATE

    strategy, sample = _adaptive_at_rest(DoorGoal(knob_pose=np.eye(4)), DoorTaskConfig())
    R = sample.tool_pose[:3, :3]
    start = strategy.tangent.copy()
    radial = np.cross([0.0, 0.0, 1.0], start)

    def qdot_for(v_world: np.ndarray) -> np.ndarray:  # joint rates that move the tool at v
        twist = np.concatenate([R.T @ v_world, np.zeros(3)])
        return np.linalg.lstsq(sample.body_jacobian, twist, rcond=None)[0]

    def drive(v_world: np.ndarray, seconds: float, t0: float) -> float:
        qdot = qdot_for(v_world)
        for k in range(round(seconds / 0.004)):
            now = t0 + k * 0.004
            strategy.command(sample, qdot, now, now, None, wrench_estimate=np.zeros(6))
        return t0 + seconds

    def turned() -> float:
        return math.degrees(math.acos(min(1.0, float(strategy.tangent @ start))))

    now = drive(-0.05 * start + 0.02 * radial, 1.0, 0.0)  # backwards, and across
    assert turned() < 1e-6
    now = drive(0.3 * radial + 0.01 * start, 0.02, now)  # a jerk, mostly across
    assert turned() <= math.degrees(ADAPTIVE_MAX_TURN_RATE * 0.02) + 1e-6
    now = drive(np.zeros(3), 0.5, now)
    off = math.radians(10.0)
    line = math.cos(off) * start + math.sin(off) * radial
    drive(0.05 * line, 2.0, now)
    assert math.degrees(math.acos(min(1.0, float(strategy.tangent @ line)))) < 0.2
