"""The force law tau = J_b^T F_b + g - D q_dot against independent computations."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mrr_supervisor.exceptions import ConfigError, DimensionError
from mrr_supervisor.force_control import (
    WRENCH_ORDER,
    ForceController,
    PullForceRegulator,
    default_damping,
    door_pull_wrench,
    estimate_tool_wrench,
    pull_speed,
    transpose_pinv_solve,
)
from mrr_supervisor.model import ArmModel

from mrr_supervisor import thesis_kinematics as tk

DESCRIPTIONS = ["thesis_urdf", "synthetic_urdf"]


@pytest.fixture(params=DESCRIPTIONS)
def arm(request: pytest.FixtureRequest) -> ArmModel:
    return ArmModel(request.getfixturevalue(request.param))


def configurations(model: ArmModel, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.maximum(model.lower_limits, -np.pi)
    hi = np.minimum(model.upper_limits, np.pi)
    return rng.uniform(lo, hi, size=(n, model.dof))


def virtual_work_torques(model: ArmModel, q: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """tau_i = F_b . (body displacement of the tool per unit q_i), by central differences of
    the forward kinematics alone: the principle of virtual work, no Jacobian involved."""
    h = 1e-6
    g_inv = tk.inverse_transform(model.tool_pose(q))
    tau = np.zeros(model.dof)
    for i in range(model.dof):
        dq = np.zeros(model.dof)
        dq[i] = h
        d_plus = pin.log6(pin.SE3(g_inv @ model.tool_pose(q + dq))).vector
        d_minus = pin.log6(pin.SE3(g_inv @ model.tool_pose(q - dq))).vector
        tau[i] = wrench @ ((d_plus - d_minus) / (2 * h))
    return tau


def test_wrench_order_is_force_then_moment() -> None:
    assert WRENCH_ORDER[:3] == ("force.x", "force.y", "force.z")
    F = pin.Force(np.array([1.0, 2, 3, 4, 5, 6]))
    np.testing.assert_array_equal(F.linear, [1, 2, 3])  # Pinocchio agrees
    np.testing.assert_array_equal(door_pull_wrench(30.0), [0, -30.0, 0, 0, 0, 0])


def test_wrench_term_is_virtual_work(arm: ArmModel) -> None:
    controller = ForceController(arm, damping=0.0, torque_limits=np.full(arm.dof, 1e9))
    rng = np.random.default_rng(11)
    for q in configurations(arm, 15, seed=12):
        F = rng.normal(size=6) * [20, 20, 20, 2, 2, 2]
        terms = controller.compute(q, np.zeros(arm.dof), F)
        np.testing.assert_allclose(terms.wrench, virtual_work_torques(arm, q, F), atol=1e-6)


def test_wrench_term_is_the_thesis_route_5_4_5_5_with_the_transpose(arm: ArmModel) -> None:
    """tau = J_s^T F_s with F_s = Ad_{g^-1}^T F_b (thesis J_s from the PoE); elbow2.m's
    Ad_{g^-1} F_b (no transpose, a mistake) gives different torques."""
    controller = ForceController(arm, damping=0.0, torque_limits=np.full(arm.dof, 1e9))
    F_b = door_pull_wrench(40.0)
    for q in configurations(arm, 10, seed=13):
        g = arm.tool_pose(q)
        Ad_inv = tk.adjoint(tk.inverse_transform(g))
        J_s = tk.spatial_jacobian_poe(q)
        tau_thesis = J_s.T @ (Ad_inv.T @ F_b)
        np.testing.assert_allclose(
            controller.compute(q, np.zeros(6), F_b).wrench, tau_thesis, atol=1e-9
        )
        tau_matlab = J_s.T @ (Ad_inv @ F_b)
        assert np.max(np.abs(tau_matlab - tau_thesis)) > 1.0


def test_gravity_and_damping_terms(arm: ArmModel) -> None:
    D = np.array([3.0, 2.0, 1.0, 0.5, 0.4, 0.1])
    controller = ForceController(arm, damping=D, torque_limits=np.full(arm.dof, 1e9))
    rng = np.random.default_rng(14)
    for q in configurations(arm, 5, seed=15):
        qdot = rng.normal(size=arm.dof)
        terms = controller.compute(q, qdot, np.zeros(6))
        np.testing.assert_allclose(terms.gravity, arm.gravity(q))
        np.testing.assert_allclose(terms.damping, -D * qdot)
        np.testing.assert_allclose(terms.tau, arm.gravity(q) - D * qdot)
        assert terms.task_scale == 1.0 and not terms.saturated.any()


def test_pull_moves_a_free_tool_toward_the_wrist(arm: ArmModel) -> None:
    """Sign check of the pull: the torques J_b^T F_b on a free arm accelerate the grasp point
    toward the wrist centre (the robot), a = J_b M^-1 J_b^T F_b."""
    controller = ForceController(arm, damping=0.0)
    for q in configurations(arm, 10, seed=16):
        sample = arm.evaluate(q)
        tau = controller.compute(q, np.zeros(arm.dof), door_pull_wrench(30.0)).wrench
        accel_tool = sample.body_jacobian @ np.linalg.solve(arm.mass_matrix(q), tau)
        toward_wrist_tool = sample.tool_pose[:3, :3].T @ (
            sample.wrist_pose[:3, 3] - sample.tool_pose[:3, 3]
        )
        assert accel_tool[:3] @ toward_wrist_tool > 0.0


@settings(max_examples=60, deadline=None)
@given(
    scale=st.floats(0.1, 50.0),
    direction=st.lists(st.floats(-1, 1), min_size=6, max_size=6),
    seed=st.integers(0, 10_000),
)
def test_limits_keep_the_wrench_direction(
    synthetic_urdf: str, scale: float, direction: list[float], seed: int
) -> None:
    arm = ArmModel(synthetic_urdf)
    limits = np.array([30.0, 40.0, 25.0, 5.0, 5.0, 3.0])
    controller = ForceController(arm, damping=0.0, torque_limits=limits)
    q = configurations(arm, 1, seed)[0]
    F = np.asarray(direction) * scale * np.array([10, 10, 10, 1, 1, 1])
    terms = controller.compute(q, np.zeros(6), F)
    assert np.all(np.abs(terms.tau) <= limits + 1e-9)
    if np.all(np.abs(terms.gravity) <= limits):
        task = terms.tau - terms.gravity
        np.testing.assert_allclose(task, terms.task_scale * terms.wrench, atol=1e-9)
        if terms.task_scale < 1.0:
            assert terms.saturated.any()
        else:
            np.testing.assert_allclose(terms.tau, terms.unlimited, atol=1e-12)


def test_wrench_estimate_inverts_the_law(arm: ArmModel) -> None:
    controller = ForceController(arm, damping=0.0, torque_limits=np.full(arm.dof, 1e9))
    rng = np.random.default_rng(17)
    q = np.array([0.2, -0.6, 1.1, 0.3, -0.3, 0.4])
    sample = arm.evaluate(q)
    F = rng.normal(size=6) * 10
    tau = controller.compute(q, np.zeros(6), F, sample=sample).tau
    np.testing.assert_allclose(estimate_tool_wrench(sample, tau), F, atol=1e-8)


def _with_singular_values(rng: np.random.Generator, s: np.ndarray) -> np.ndarray:
    """A random n x n matrix with the singular values ``s`` (orthogonal factors from QR)."""
    n = len(s)
    u, _ = np.linalg.qr(rng.normal(size=(n, n)))
    v, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return u @ np.diag(s) @ v.T


@pytest.mark.parametrize("seed", range(4))
def test_transpose_solve_matches_pinv_on_well_conditioned_jacobians(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(500):
        if rng.random() < 0.5:
            jac = rng.normal(size=(6, 6))  # generic (condition numbers up to a few 1e3)
        else:  # condition number 1..150, well below the bound's reach of 1/rcond = 1e3
            s = np.sort(rng.uniform(1.0, 150.0, 6))[::-1] * 10.0 ** rng.uniform(-2, 2)
            s[0] = s[-1] * 10.0 ** rng.uniform(0.0, np.log10(150.0))
            jac = _with_singular_values(rng, np.sort(s)[::-1])
        rhs = rng.normal(size=6) * 10.0
        expected = np.linalg.pinv(jac.T, rcond=1e-3) @ rhs
        got = transpose_pinv_solve(jac, rhs, 1e-3)
        cond = np.linalg.cond(jac)
        if cond < 1e3:  # no singular value cut off: the exact inverse, to rounding
            scale = float(np.linalg.norm(expected))
            np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-12 * cond * scale)
        else:  # beyond the cut-off both are the same truncated pseudo-inverse
            np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("seed", range(3))
def test_transpose_solve_is_the_truncated_pinv_near_and_at_singularities(seed: int) -> None:
    """Rank-deficient, near-singular and non-square: the pseudo-inverse, bit for bit."""
    rng = np.random.default_rng(100 + seed)
    cases = []
    for exponent in (3.5, 4.0, 8.0, 12.0, 16.0, 30.0):  # sigma_min = 10^-exponent sigma_max
        s = np.sort(rng.uniform(1.0, 3.0, 6))[::-1]
        s[-1] = s[0] * 10.0**-exponent
        cases.append(_with_singular_values(rng, s))
    rank5 = rng.normal(size=(6, 6))
    rank5[:, 4] = 2.0 * rank5[:, 1]  # two parallel joint axes: exactly singular
    cases += [rank5, np.zeros((6, 6)), rng.normal(size=(6, 5)), rng.normal(size=(6, 7))]
    for jac in cases:
        rhs = rng.normal(size=jac.shape[1]) * 10.0
        got = transpose_pinv_solve(jac, rhs, 1e-3)
        np.testing.assert_array_equal(got, np.linalg.pinv(jac.T, rcond=1e-3) @ rhs)
        assert np.all(np.isfinite(got))
        # bounded by |rhs| / (rcond sigma_max): the cut-off keeps the gain finite
        s_max = np.linalg.norm(jac, 2)
        if s_max > 0.0:
            assert np.linalg.norm(got) <= np.linalg.norm(rhs) / (1e-3 * s_max) * (1 + 1e-9)


def test_wrench_estimate_matches_the_pinv_along_a_pull(arm: ArmModel) -> None:
    """At the arm's own Jacobians (random postures) the estimate is the pinv answer."""
    rng = np.random.default_rng(21)
    for q in configurations(arm, 200, seed=22):
        sample = arm.evaluate(q)
        tau = rng.normal(size=arm.dof) * 5.0
        expected = np.linalg.pinv(sample.body_jacobian.T, rcond=1e-3) @ (tau - sample.gravity)
        cond = np.linalg.cond(sample.body_jacobian)
        scale = float(np.linalg.norm(expected))
        np.testing.assert_allclose(
            estimate_tool_wrench(sample, tau), expected, rtol=0.0, atol=1e-12 * cond * scale
        )


def test_default_damping_and_bad_configuration(arm: ArmModel) -> None:
    q = np.zeros(arm.dof)
    D = default_damping(arm, q, time_constant=0.5)
    np.testing.assert_allclose(D, np.diag(arm.mass_matrix(q)) / 0.5)
    assert np.all(D > 0)
    controller = ForceController(arm, damping={"shoulder": 2.0})
    assert controller.damping[1] == 2.0 and controller.damping[0] == 0.0
    with pytest.raises(ConfigError, match=">= 0"):
        ForceController(arm, damping=-1.0)
    with pytest.raises(DimensionError):
        ForceController(arm, damping=1.0, torque_limits=[1.0, 2.0])
    with pytest.raises(ConfigError, match="pull force"):
        door_pull_wrench(-3.0)


def _door_on_regulator(
    need: float, max_force: float, seconds: float = 20.0, dt: float = 0.008
) -> tuple[PullForceRegulator, float, float]:
    """A door seen at the knob: mass 10 kg, Coulomb friction ``need`` N with stiction (it stays
    shut until the pull exceeds it), viscous 5 N/(m/s). Returns the regulator, the knob speed
    and the last force after ``seconds`` of the regulator pulling at 125 Hz."""
    regulator = PullForceRegulator(speed=0.08, max_force=max_force)
    v, force, mass, viscous = 0.0, 0.0, 10.0, 5.0
    for _ in range(round(seconds / dt)):
        force = regulator.update(v, dt)
        assert 0.0 <= force <= max_force
        if v == 0.0 and force <= need:
            continue  # stuck
        v = max(0.0, v + (force - need - viscous * v) / mass * dt)
    return regulator, v, force


def test_pull_regulator_finds_the_force_the_door_needs_at_the_pull_speed():
    # eq. (5.2): a slow pull needs F = M_f / r; here 22.5 N (18 N·m at 0.8 m) + viscous
    regulator, v, force = _door_on_regulator(need=22.5, max_force=45.0)
    assert v == pytest.approx(0.08, rel=0.05)
    assert force == pytest.approx(22.5 + 5.0 * 0.08, rel=0.03)
    # the next pull starts below what the last one settled at, not from zero
    settled = regulator.integral
    regulator.restart()
    assert regulator.integral == pytest.approx(0.8 * settled)


def test_pull_regulator_never_exceeds_the_goal_force_and_stalls_there():
    _, v, force = _door_on_regulator(need=50.0, max_force=45.0)
    assert v == 0.0 and force == pytest.approx(45.0)


@pytest.mark.parametrize("field", ["speed", "max_force", "k_i", "k_p"])
def test_pull_regulator_rejects_bad_settings(field):
    settings = {"speed": 0.08, "max_force": 30.0, field: 0.0}
    with pytest.raises(ConfigError, match=field):
        PullForceRegulator(**settings)


def test_pull_speed_is_the_tool_speed_along_minus_y(arm):
    sample = arm.evaluate(configurations(arm, 1, seed=4)[0])
    twist = [0.0, -0.05, 0.0, 0.0, 0.0, 0.0]  # 5 cm/s toward the wrist centre, no turn
    qdot = np.linalg.lstsq(sample.body_jacobian, twist, rcond=None)[0]
    assert pull_speed(sample, qdot) == pytest.approx(0.05, abs=1e-9)
