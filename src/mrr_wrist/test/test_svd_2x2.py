"""The closed-form 2x2 SVD of mrr_wrist.dauj against numpy's (LAPACK) SVD.

Singular values are compared to 1e-12 of sigma_max: that is the accuracy both methods have
(a backward-stable SVD gets every singular value to a few eps * sigma_max, and no better for a
small one, whose relative error grows with the condition number). Where the matrix is well
conditioned the small singular value is also compared relatively. Singular vectors are only
defined up to a common sign per pair, and not at all when sigma_max = sigma_min, so the
vectors are checked through what they must satisfy: orthonormal, U diag(s) V^T = A, and the
same projectors u_i v_i^T as numpy's where the singular values are well apart.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mrr_wrist import dauj

REL = 1e-12
SEEDS = range(3)


def _closed_form(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    u, s, vt = dauj.svd_2x2(*(float(x) for x in m.ravel()))
    return np.array(u).reshape(2, 2), np.array(s), np.array(vt).reshape(2, 2)


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _random_orthogonal(rng: np.random.Generator) -> np.ndarray:
    """A rotation or a reflection, uniformly."""
    q = _rotation(rng.uniform(-math.pi, math.pi))
    return q if rng.random() < 0.5 else q @ np.diag([1.0, -1.0])


def _matrices(seed: int) -> list[np.ndarray]:
    """Generic, rank-deficient, near-singular, isotropic and badly scaled 2x2 matrices."""
    rng = np.random.default_rng(seed)
    out: list[np.ndarray] = []
    out += list(rng.normal(size=(1000, 2, 2)))  # generic
    out += list(rng.uniform(-1.0, 1.0, size=(500, 2, 2)))
    for _ in range(300):  # rank 1 as an outer product (numerically rank 1 to rounding)
        out.append(np.outer(rng.normal(size=2), rng.normal(size=2)))
    for _ in range(200):  # exactly rank 1: one row a power-of-two multiple of the other
        row = rng.normal(size=2)
        scale = 2.0 ** int(rng.integers(-4, 5)) * float(rng.choice([1.0, -1.0]))
        m = np.array([row, scale * row])
        out.append(m if rng.random() < 0.5 else m.T)
    for exponent in range(1, 17):  # near-singular: sigma_min / sigma_max = 10^-exponent
        for _ in range(40):
            s = np.diag([1.0, 10.0**-exponent]) * rng.uniform(0.1, 10.0)
            out.append(_random_orthogonal(rng) @ s @ _random_orthogonal(rng))
    for _ in range(100):  # sigma_max = sigma_min: scaled rotations and reflections
        out.append(rng.uniform(0.1, 10.0) * _random_orthogonal(rng))
    for _ in range(100):  # diagonal and triangular, with a tiny entry
        a, b, c = rng.normal(size=3)
        tiny = 10.0 ** float(rng.uniform(-300, -10))
        out.append(np.array([[a, b], [0.0, tiny]]))
        out.append(np.array([[tiny, 0.0], [c, a]]))
        out.append(np.diag([a, tiny]))
    for _ in range(100):  # huge and tiny scales (the determinant would over- or underflow)
        scale = 10.0 ** float(rng.choice([-200, -150, -100, 100, 150, 200, 300]))
        out.append(scale * rng.normal(size=(2, 2)))
    out += [
        np.zeros((2, 2)),
        np.eye(2),
        -np.eye(2),
        np.diag([1.0, -1.0]),
        np.diag([0.0, 3.0]),
        np.array([[0.0, 1.0], [0.0, 0.0]]),
        np.array([[0.0, 0.0], [2.0, 0.0]]),
        np.array([[1.0, 1.0], [1.0, 1.0]]),
        np.array([[-0.0, 0.0], [0.0, -1.0]]),
    ]
    return out


@pytest.mark.parametrize("seed", SEEDS)
def test_singular_values_match_numpy(seed: int) -> None:
    for m in _matrices(seed):
        expected = np.linalg.svd(m, compute_uv=False)
        got = np.array(dauj.singular_values_2x2(*(float(x) for x in m.ravel())))
        _, s_from_svd, _ = _closed_form(m)
        scale = expected[0]
        np.testing.assert_allclose(got, expected, rtol=REL, atol=REL * scale, err_msg=str(m))
        assert got[0] >= got[1] >= 0.0
        np.testing.assert_array_equal(s_from_svd, got)
        if expected[1] > 1e-3 * expected[0]:  # well conditioned: sigma_min to 1e-12 relative
            assert got[1] == pytest.approx(expected[1], rel=REL), m


@pytest.mark.parametrize("seed", SEEDS)
def test_singular_vectors_reconstruct_and_match_numpy(seed: int) -> None:
    for m in _matrices(seed):
        u, s, vt = _closed_form(m)
        scale = max(float(np.max(np.abs(m))), np.finfo(float).tiny)
        np.testing.assert_allclose(u @ u.T, np.eye(2), atol=1e-14)
        np.testing.assert_allclose(vt @ vt.T, np.eye(2), atol=1e-14)
        np.testing.assert_allclose(u @ np.diag(s) @ vt, m, atol=REL * scale, rtol=0.0)
        nu, ns, nvt = np.linalg.svd(m)
        for i in range(2):
            gap = min(abs(ns[i] - ns[1 - i]), ns[i] + ns[1 - i]) / ns[0] if ns[0] else 0.0
            if gap < 1e-3:
                continue  # a singular vector of a (nearly) repeated singular value is arbitrary
            if i == 1 and ns[1] <= 1e-8 * ns[0]:
                # sigma_min at rounding level: the sign of its pair is that of the rounded
                # determinant (noise); A = U diag(s) V^T above is all that is defined
                continue
            # u_i v_i^T is free of the sign ambiguity
            ours = np.outer(u[:, i], vt[i])
            theirs = np.outer(nu[:, i], nvt[i])
            np.testing.assert_allclose(ours, theirs, atol=1e-12 / gap, err_msg=str(m))


@pytest.mark.parametrize("seed", SEEDS)
def test_pseudo_inverse_matches_numpy(seed: int) -> None:
    """V diag(1/s) U^T against np.linalg.pinv where the matrix is invertible and not too ill."""
    for m in _matrices(seed):
        ns = np.linalg.svd(m, compute_uv=False)
        if ns[0] == 0.0 or ns[1] < 1e-6 * ns[0]:
            continue
        u, s, vt = _closed_form(m)
        ours = vt.T @ np.diag(1.0 / s) @ u.T
        expected = np.linalg.pinv(m)
        # relative accuracy of an inverse: about eps times the condition number
        cond = ns[0] / ns[1]
        np.testing.assert_allclose(
            ours, expected, atol=1e-14 * cond * float(np.max(np.abs(expected))), rtol=0.0
        )


def test_rank_one_and_zero_have_exact_zero_singular_value() -> None:
    for m in ([[0.0, 0.0], [0.0, 0.0]], [[2.0, -4.0], [1.0, -2.0]], [[0.0, 5.0], [0.0, 3.0]]):
        assert dauj.singular_values_2x2(*(x for row in m for x in row))[1] == 0.0
    assert dauj.svd_2x2(0.0, 0.0, 0.0, 0.0) == (
        (1.0, -0.0, 0.0, 1.0),
        (0.0, 0.0),
        (1.0, -0.0, 0.0, 1.0),
    )


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_entries_are_rejected(bad: float) -> None:
    """numpy raises LinAlgError (a ValueError) there; so does the closed form."""
    with pytest.raises(ValueError, match="non-finite"):
        dauj.svd_2x2(1.0, bad, 0.0, 1.0)
    with pytest.raises(ValueError, match="non-finite"):
        dauj.singular_values_2x2(bad, 0.0, 0.0, 1.0)


def test_wrist_jacobian_singular_values_match_numpy_down_to_the_straight_wrist() -> None:
    """The matrix the wrist decomposes every cycle, J2 J1, over the box and near beta = 0."""
    rng = np.random.default_rng(7)
    phi = dauj.DEFAULT_PHI
    configs = [
        dauj.inverse(*rng.uniform(-dauj.PITCH_YAW_LIMIT, dauj.PITCH_YAW_LIMIT, 2), phi)
        for _ in range(2000)
    ]
    for beta in (1e-2, 1e-4, 1e-6, 1e-9, 1e-12, 0.0):
        for alpha in rng.uniform(-math.pi, math.pi, 20):
            half = math.acos(math.tan(beta / 2.0) / math.tan(phi))
            configs.append((alpha - math.pi + half, alpha - math.pi - half))
    for theta in configs:
        jac = dauj.jacobian_motor_to_pitch_yaw(*theta, phi)
        expected = np.linalg.svd(jac, compute_uv=False)
        got = dauj.singular_values_2x2(*(float(x) for x in jac.ravel()))
        np.testing.assert_allclose(got, expected, rtol=REL, atol=REL * expected[0])
        cond = dauj.condition_number(*theta, phi)
        if expected[1] > 1e-3 * expected[0]:
            assert cond == pytest.approx(expected[0] / expected[1], rel=1e-11)
        else:
            assert cond > 1e2


def _estimate_with_numpy_svd(theta1: float, theta3: float, tau1: float, tau3: float, phi: float):
    """The damped (4-30) as it was computed with np.linalg.svd, as a reference."""
    jac = dauj.jacobian_motor_to_pitch_yaw(theta1, theta3, phi)
    u, s, vt = np.linalg.svd(jac)
    threshold = s[0] / dauj.DAMPING_CONDITION
    lambda_sq = np.where(s < threshold, threshold**2 * (1.0 - (s / threshold) ** 2), 0.0)
    tau = u @ (s / (s**2 + lambda_sq) * (vt @ np.array([tau1, tau3])))
    condition = s[0] / s[1] if s[1] > s[0] * np.finfo(float).eps else 1.0 / np.finfo(float).eps
    return tau, float(condition), float(math.sqrt(lambda_sq[1]))


def test_output_torque_estimate_matches_the_numpy_svd_version() -> None:
    rng = np.random.default_rng(30)
    phi = dauj.DEFAULT_PHI
    for _ in range(3000):
        pitch, yaw = rng.uniform(-dauj.PITCH_YAW_LIMIT, dauj.PITCH_YAW_LIMIT, 2)
        if rng.random() < 0.3:  # near and on the straight wrist, inside the damped zone too
            pitch, yaw = np.array([pitch, yaw]) * 10.0 ** float(rng.uniform(-14, -1))
        if rng.random() < 0.02:
            pitch = yaw = 0.0
        theta = dauj.inverse(float(pitch), float(yaw), phi, branch=int(rng.choice([1, -1])))
        tau_m = rng.normal(0.0, 3.0, 2)
        est = dauj.estimate_output_torques(*theta, *tau_m, phi)
        tau, condition, damping = _estimate_with_numpy_svd(*theta, *tau_m, phi)
        s_max = dauj.singular_values_2x2(*dauj.jacobian_motor_to_pitch_yaw(*theta, phi).ravel())[0]
        # the result's size is at most |tau_m| / sigma_max * DAMPING_CONDITION
        scale = float(np.linalg.norm(tau_m)) / s_max * dauj.DAMPING_CONDITION
        np.testing.assert_allclose([est.tau_pitch, est.tau_yaw], tau, rtol=0.0, atol=1e-12 * scale)
        if condition < 1e3:
            assert est.condition_number == pytest.approx(condition, rel=1e-11)
        else:  # sigma_min is known to eps * sigma_max only, in both
            assert est.condition_number > 1e2
        assert est.damping == pytest.approx(damping, rel=1e-9, abs=1e-12 * s_max)


def test_per_cycle_results_are_python_floats_for_numpy_scalar_inputs() -> None:
    """As when they came out of numpy arrays through float(): messages take them as they are."""
    theta = tuple(np.float64(t) for t in dauj.inverse(0.2, -0.1, dauj.DEFAULT_PHI))
    tau = (np.float64(0.3), np.float64(-0.2))
    est = dauj.estimate_output_torques(
        *theta, *tau, dauj.DEFAULT_PHI, reliable_condition=np.float64(10.0)
    )
    for value in (est.tau_pitch, est.tau_yaw, est.condition_number, est.damping):
        assert type(value) is float
    assert type(est.reliable) is bool
    for pair in (
        dauj.output_velocities(*theta, *tau, dauj.DEFAULT_PHI),
        dauj.motor_torques(*theta, *tau, dauj.DEFAULT_PHI),
    ):
        assert all(type(v) is float for v in pair)
    assert type(dauj.condition_number(*theta, dauj.DEFAULT_PHI)) is float
