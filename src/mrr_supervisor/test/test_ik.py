"""Damped-least-squares IK and joint-space interpolation."""

from __future__ import annotations

import numpy as np
import pytest
from mrr_supervisor.exceptions import ConfigError
from mrr_supervisor.ik import IkOptions, offset_along_tool, plan_joint_path, solve_ik
from mrr_supervisor.model import ArmModel

DESCRIPTIONS = ["thesis_urdf", "synthetic_urdf"]
# A working posture in front of a door: wrist centre about 1.05 m high, gripper horizontal.
READY = np.array([0.0, -1.0, 0.7, 0.0, 0.3, 0.0])


@pytest.fixture(params=DESCRIPTIONS)
def arm(request: pytest.FixtureRequest) -> ArmModel:
    return ArmModel(request.getfixturevalue(request.param))


def reachable_targets(arm: ArmModel, n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(q_true, tool pose) pairs with q_true inside the limits, near the working posture."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = np.clip(READY + rng.uniform(-0.5, 0.5, arm.dof), arm.lower_limits, arm.upper_limits)
        out.append((q, arm.tool_pose(q)))
    return out


def test_converges_on_reachable_targets(arm: ArmModel) -> None:
    for _, target in reachable_targets(arm, 15, seed=21):
        result = solve_ik(arm, target, READY)
        assert result.success, result.message
        g = arm.tool_pose(result.q)
        assert np.linalg.norm(g[:3, 3] - target[:3, 3]) <= 1e-4
        rot = g[:3, :3].T @ target[:3, :3]
        assert np.arccos(np.clip((np.trace(rot) - 1) / 2, -1, 1)) <= 1e-3
        assert np.all(result.q >= arm.lower_limits) and np.all(result.q <= arm.upper_limits)


def test_pre_grasp_then_grasp(arm: ArmModel) -> None:
    grasp = arm.tool_pose(READY + np.array([0.1, 0.05, -0.1, 0.05, -0.1, 0.0]))
    pre = offset_along_tool(grasp, -0.10)
    np.testing.assert_allclose(pre[:3, 3], grasp[:3, 3] - 0.10 * grasp[:3, 1])
    r_pre = solve_ik(arm, pre, READY)
    r_grasp = solve_ik(arm, grasp, r_pre.q)
    assert r_pre.success and r_grasp.success
    # Warm-started from the pre-grasp solution, the grasp solution stays on the same elbow
    # branch and the straight-back move needs almost no waist, yaw or roll motion.
    assert np.sign(r_grasp.q[2]) == np.sign(r_pre.q[2])
    assert np.max(np.abs((r_grasp.q - r_pre.q)[[0, 3, 5]])) < 0.05


def test_reports_failure_out_of_reach(arm: ArmModel) -> None:
    target = np.eye(4)
    target[:3, 3] = [0.0, 2.0, 0.8]  # 2 m away; the arm reaches 0.96 m from the shoulder
    result = solve_ik(arm, target, READY, IkOptions(max_iterations=100, restarts=1))
    assert not result.success
    assert result.position_error > 0.9
    assert "no joint configuration" in result.message and "mm" in result.message


def test_reports_failure_beyond_the_wrist_limits(arm: ArmModel) -> None:
    """A reachable point with the gripper pointing straight up: needs pitch far past 30 deg."""
    target = np.eye(4)
    target[:3, :3] = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # tool y along base z
    target[:3, 3] = [0.0, 0.5, 0.9]
    result = solve_ik(arm, target, READY, IkOptions(max_iterations=150, restarts=2))
    assert not result.success
    assert np.all(result.q >= arm.lower_limits - 1e-12)
    assert np.all(result.q <= arm.upper_limits + 1e-12)


def test_interpolation_respects_velocity_limits(arm: ArmModel) -> None:
    a = READY
    b = READY + np.array([0.8, -0.3, 0.5, 0.2, -0.2, 1.0])
    c = READY
    traj = plan_joint_path([a, b, c], arm.velocity_limits, speed_fraction=0.5)
    np.testing.assert_allclose(traj.sample(0.0)[0], a)
    np.testing.assert_allclose(traj.sample(traj.durations[0])[0], b, atol=1e-12)
    np.testing.assert_allclose(traj.sample(traj.duration + 1.0)[0], c)
    ts = np.linspace(0.0, traj.duration, 4001)
    qs = np.array([traj.sample(t)[0] for t in ts])
    vs = np.array([traj.sample(t)[1] for t in ts])
    limit = 0.5 * arm.velocity_limits
    assert np.all(np.abs(vs) <= limit * (1 + 1e-9))
    assert np.max(np.abs(vs) / limit) > 0.99  # the slowest joint sets the pace
    # The reported velocity is the derivative of the reported position.
    fd = np.gradient(qs, ts, axis=0)
    np.testing.assert_allclose(fd[5:-5], vs[5:-5], atol=2e-3)
    with pytest.raises(ConfigError):
        plan_joint_path([a], arm.velocity_limits)
