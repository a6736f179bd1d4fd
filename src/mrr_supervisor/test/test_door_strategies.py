"""The registry of the door task's pull strategies, and what each declares for the pull."""

from __future__ import annotations

import numpy as np
import pytest
from mrr_protocol.codec import Mode
from mrr_supervisor.door_strategies import (
    STRATEGIES,
    ForcePull,
    MultimodePull,
    PositionPull,
    PullStrategy,
    strategy_class,
)
from mrr_supervisor.door_task import DoorGoal, DoorTask, Stage, Strategy, stage_modes
from mrr_supervisor.exceptions import ConfigError, UnknownStrategy

NAMES = ["waist", "shoulder", "elbow", "wrist_yaw", "wrist_pitch", "gripper_roll"]


def test_every_strategy_of_the_goal_has_one_class() -> None:
    assert set(STRATEGIES) == {s.value for s in Strategy}
    assert {"force": ForcePull, "multimode": MultimodePull, "position": PositionPull} == STRATEGIES
    for name, cls in STRATEGIES.items():
        assert issubclass(cls, PullStrategy) and cls.name == name
        assert strategy_class(name) is cls


def test_an_unknown_strategy_name_lists_the_known_ones() -> None:
    with pytest.raises(UnknownStrategy) as err:
        strategy_class("impedance")
    message = str(err.value)
    assert "unknown strategy 'impedance'" in message
    assert "one of force, multimode, position" in message
    assert err.value.known == ["force", "multimode", "position"]
    assert isinstance(err.value, ConfigError)  # the supervisor rejects the goal with it


def test_each_strategy_declares_the_pull_modes_stage_modes_uses() -> None:
    assert set(ForcePull.pull_modes(NAMES, "").values()) == {Mode.TORQUE}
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
    for cls in (ForcePull, PositionPull):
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
