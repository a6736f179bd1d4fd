"""Tests of the DAUJ wrist relations (thesis ch. 4) in mrr_wrist.dauj."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mrr_wrist.exceptions import InvalidPhi, OutOfWorkspace

from mrr_wrist import dauj

PHI = dauj.DEFAULT_PHI
LIMIT = dauj.PITCH_YAW_LIMIT
FD_STEP = 1e-6


def _grid(n: int = 61) -> list[tuple[float, float]]:
    values = np.linspace(-LIMIT, LIMIT, n)
    return [(float(p), float(y)) for p in values for y in values]


def _beta_of(pitch: float, yaw: float) -> float:
    """Tilt of the output link from the straight wrist, from the link direction (4-14)."""
    return math.acos(float(dauj.link_direction(pitch, yaw)[2]))


def _motor_config_with_beta(beta: float, alpha: float, phi: float = PHI) -> tuple[float, float]:
    """Motor angles for a given (alpha, beta), solved from (4-11), (4-12) by hand."""
    half_difference = math.acos(math.tan(beta / 2.0) / math.tan(phi))
    mean = alpha - math.pi
    return mean + half_difference, mean - half_difference


def _fd_jacobian(func, x: np.ndarray) -> np.ndarray:
    cols = []
    for i in range(2):
        step = np.zeros(2)
        step[i] = FD_STEP
        plus = np.array(func(*(x + step)))
        minus = np.array(func(*(x - step)))
        cols.append((plus - minus) / (2.0 * FD_STEP))
    return np.column_stack(cols)


def _random_motor_configs(rng: np.random.Generator, count: int, min_beta: float):
    """Motor configurations inside the +-30 deg box with |beta| >= min_beta, multi-turn."""
    configs = []
    while len(configs) < count:
        pitch, yaw = rng.uniform(-LIMIT, LIMIT, size=2)
        if _beta_of(pitch, yaw) < min_beta:
            continue
        branch = int(rng.choice([1, -1]))
        theta1, theta3 = dauj.inverse(pitch, yaw, PHI, branch=branch)
        turns = rng.integers(-2, 3, size=2) * 2.0 * math.pi
        configs.append((theta1 + turns[0], theta3 + turns[1]))
    return configs


# ---------------------------------------------------------------- position analysis


@pytest.mark.parametrize("branch", [1, -1])
def test_round_trip_over_workspace_grid(branch: int) -> None:
    worst = 0.0
    for pitch, yaw in _grid():
        theta1, theta3 = dauj.inverse(pitch, yaw, PHI, branch=branch)
        assert -math.pi <= theta1 < math.pi
        assert -math.pi <= theta3 < math.pi
        back = dauj.forward(theta1, theta3, PHI)
        worst = max(worst, abs(back[0] - pitch), abs(back[1] - yaw))
    assert worst < 1e-9


def test_round_trip_over_whole_reachable_cone() -> None:
    """Polar grid up to the reach of the oblique joint, |beta| <= 2 phi, beyond the box."""
    for phi in (dauj.minimum_phi() + 1e-9, PHI, math.radians(40.0)):
        for beta in np.linspace(0.0, 2.0 * phi, 41):
            for alpha in np.linspace(-math.pi, math.pi, 73):
                direction = np.array(
                    [math.sin(beta) * math.cos(alpha), math.sin(beta) * math.sin(alpha)]
                )
                pitch = math.atan2(direction[0], math.cos(beta))
                yaw = math.atan2(direction[1], math.cos(beta))
                back = dauj.forward(*dauj.inverse(pitch, yaw, phi), phi)
                assert back == pytest.approx((pitch, yaw), abs=1e-9)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    theta1=st.floats(-20.0, 20.0, allow_nan=False),
    theta3=st.floats(-20.0, 20.0, allow_nan=False),
)
def test_motor_side_round_trip_any_turns(theta1: float, theta3: float) -> None:
    """Any multi-turn motor pair maps to a direction that inverse/forward reproduce."""
    pitch, yaw = dauj.forward(theta1, theta3, PHI)
    assert _beta_of(pitch, yaw) <= 2.0 * PHI + 1e-12
    again = dauj.forward(*dauj.inverse(pitch, yaw, PHI), PHI)
    assert again == pytest.approx((pitch, yaw), abs=1e-9)


def test_motor_angles_are_two_pi_periodic() -> None:
    rng = np.random.default_rng(61)
    for theta1, theta3 in rng.uniform(-math.pi, math.pi, size=(50, 2)):
        base = dauj.forward(theta1, theta3, PHI)
        assert dauj.forward(theta1 + 2 * math.pi, theta3, PHI) == pytest.approx(base, abs=1e-12)
        assert dauj.forward(theta1, theta3 - 2 * math.pi, PHI) == pytest.approx(base, abs=1e-12)


def test_straight_wrist_motor_angles() -> None:
    # (4-16) with delta = gamma = 0: beta = 0, alpha = 0; (4-13): acos(0) = pi/2, so
    # theta1 = pi/2 - pi and theta3 = -pi/2 - pi = pi/2 (mod 2 pi).
    assert dauj.inverse(0.0, 0.0, PHI) == pytest.approx((-math.pi / 2, math.pi / 2))
    assert dauj.inverse(0.0, 0.0, PHI, branch=-1) == pytest.approx((math.pi / 2, -math.pi / 2))
    assert dauj.forward(-math.pi / 2, math.pi / 2, PHI) == pytest.approx((0.0, 0.0), abs=1e-15)


def test_inverse_quadrants_follow_the_signs_of_pitch_and_yaw() -> None:
    """(4-16b) as printed, atan2(tan delta, cos alpha), breaks for delta < 0; ours must not."""
    for pitch, yaw in [(-0.3, 0.0), (0.0, -0.3), (-0.2, -0.25), (0.0, 0.4), (-0.4, 0.1)]:
        back = dauj.forward(*dauj.inverse(pitch, yaw, PHI), PHI)
        assert back == pytest.approx((pitch, yaw), abs=1e-12)


def test_inverse_rejects_unreachable_direction() -> None:
    with pytest.raises(OutOfWorkspace, match="exceeds 2 phi"):
        dauj.inverse(math.radians(45.0), math.radians(45.0), PHI)
    with pytest.raises(OutOfWorkspace, match="below 90 deg"):
        dauj.inverse(math.pi / 2, 0.0, PHI)
    with pytest.raises(ValueError, match="branch"):
        dauj.inverse(0.1, 0.1, PHI, branch=0)


@pytest.mark.parametrize("phi", [0.0, -0.1, math.pi / 4, 1.0, float("nan")])
def test_invalid_phi_is_rejected(phi: float) -> None:
    with pytest.raises(InvalidPhi, match="phi"):
        dauj.forward(0.0, 0.0, phi)


# ---------------------------------------------------------------- workspace and phi


def test_minimum_phi_puts_the_corner_on_the_cone_edge() -> None:
    phi_min = dauj.minimum_phi()
    assert math.degrees(phi_min) == pytest.approx(19.6, abs=0.05)
    assert _beta_of(LIMIT, LIMIT) == pytest.approx(2.0 * phi_min, abs=1e-12)


def test_default_phi_reaches_all_corners() -> None:
    assert math.radians(19.6) <= dauj.DEFAULT_PHI
    assert dauj.minimum_phi() <= dauj.DEFAULT_PHI
    for sp in (1, -1):
        for sy in (1, -1):
            pitch, yaw = sp * LIMIT, sy * LIMIT
            assert dauj.in_workspace(pitch, yaw)
            dauj.check_workspace(pitch, yaw)
            back = dauj.forward(*dauj.inverse(pitch, yaw, PHI), PHI)
            assert back == pytest.approx((pitch, yaw), abs=1e-12)


def test_corners_unreachable_below_minimum_phi() -> None:
    phi = dauj.minimum_phi() - math.radians(0.5)
    assert not dauj.in_workspace(LIMIT, LIMIT, phi)
    with pytest.raises(OutOfWorkspace, match="beta"):
        dauj.check_workspace(LIMIT, -LIMIT, phi)
    with pytest.raises(OutOfWorkspace):
        dauj.inverse(LIMIT, LIMIT, phi)
    # The edge midpoints need only beta = 30 deg and stay reachable.
    assert dauj.in_workspace(LIMIT, 0.0, phi)


def test_workspace_box_bounds() -> None:
    assert dauj.in_workspace(0.0, 0.0)
    assert not dauj.in_workspace(math.radians(30.5), 0.0)
    assert not dauj.in_workspace(0.0, math.radians(-30.5))
    assert not dauj.in_workspace(float("nan"), 0.0)
    with pytest.raises(OutOfWorkspace, match="yaw"):
        dauj.check_workspace(0.0, math.radians(31.0))


def test_default_phi_keeps_corners_well_conditioned() -> None:
    """The justification of DEFAULT_PHI: corners nearly isotropic, far from beta = 2 phi."""
    theta1, theta3 = dauj.inverse(LIMIT, LIMIT, PHI)
    assert dauj.condition_number(theta1, theta3, PHI) < 1.2
    assert 2.0 * PHI - _beta_of(LIMIT, LIMIT) > math.radians(10.0)
    tight = dauj.minimum_phi() + math.radians(0.01)
    t1, t3 = dauj.inverse(LIMIT, LIMIT, tight)
    assert dauj.condition_number(t1, t3, tight) > 20.0


# ---------------------------------------------------------------- Jacobians


def test_j1_against_finite_differences() -> None:
    rng = np.random.default_rng(19)
    for theta in rng.uniform(-2 * math.pi, 2 * math.pi, size=(200, 2)):
        for phi in (PHI, math.radians(20.0), math.radians(35.0)):
            numeric = _fd_jacobian(lambda a, b, phi=phi: dauj.motor_to_ab(a, b, phi), theta)
            analytic = dauj.jacobian_motor_to_ab(theta[0], theta[1], phi)
            np.testing.assert_allclose(analytic, numeric, atol=1e-8)


def test_j1_uses_theta3_not_theta2() -> None:
    """beta depends on theta1 - theta3 (the thesis's (4-17b) prints theta2), so
    d beta/d theta3 = +Omega = -d/d theta1."""
    j1 = dauj.jacobian_motor_to_ab(0.3, -1.1, PHI)
    assert j1[1, 1] == pytest.approx(-j1[1, 0])
    assert abs(j1[1, 1]) > 0.1


def test_j2_against_finite_differences() -> None:
    rng = np.random.default_rng(26)
    for alpha, beta in zip(
        rng.uniform(-math.pi, math.pi, 300), rng.uniform(-1.2, 1.2, 300), strict=True
    ):
        numeric = _fd_jacobian(dauj.ab_to_pitch_yaw, np.array([alpha, beta]))
        analytic = dauj.jacobian_ab_to_pitch_yaw(alpha, beta)
        np.testing.assert_allclose(analytic, numeric, atol=1e-7)


def test_full_jacobian_against_finite_differences_of_forward() -> None:
    rng = np.random.default_rng(23)
    for theta in _random_motor_configs(rng, 200, min_beta=0.0):
        numeric = _fd_jacobian(lambda a, b: dauj.forward(a, b, PHI), np.array(theta))
        analytic = dauj.jacobian_motor_to_pitch_yaw(*theta, PHI)
        np.testing.assert_allclose(analytic, numeric, atol=1e-7)


def test_j2_singular_on_the_straight_wrist() -> None:
    for alpha in np.linspace(-math.pi, math.pi, 9):
        assert abs(np.linalg.det(dauj.jacobian_ab_to_pitch_yaw(alpha, 0.0))) < 1e-15
        assert abs(np.linalg.det(dauj.jacobian_ab_to_pitch_yaw(alpha, 0.2))) > 0.1


# ---------------------------------------------------------------- torques


def _output_rates_fd(theta: tuple[float, float], theta_dot: np.ndarray) -> np.ndarray:
    """Pitch/yaw rates by a central difference of forward along theta_dot (no Jacobian)."""
    h = 1e-6
    plus = np.array(dauj.forward(theta[0] + h * theta_dot[0], theta[1] + h * theta_dot[1], PHI))
    minus = np.array(dauj.forward(theta[0] - h * theta_dot[0], theta[1] - h * theta_dot[1], PHI))
    return (plus - minus) / (2.0 * h)


def test_virtual_power_balance_motor_torques() -> None:
    """(4-28): tau_m . theta_dot = tau_out . omega_out, omega_out from forward alone."""
    rng = np.random.default_rng(28)
    for theta in _random_motor_configs(rng, 300, min_beta=0.0):
        tau_out = rng.normal(0.0, 5.0, size=2)
        theta_dot = rng.normal(0.0, 1.0, size=2)
        tau_m = np.array(dauj.motor_torques(*theta, *tau_out, PHI))
        motor_power = float(tau_m @ theta_dot)
        output_power = float(tau_out @ _output_rates_fd(theta, theta_dot))
        assert motor_power == pytest.approx(output_power, rel=1e-6, abs=1e-7)


def test_virtual_power_balance_output_torques() -> None:
    """(4-30) away from the singularity: the estimate balances the motor power."""
    rng = np.random.default_rng(30)
    for theta in _random_motor_configs(rng, 300, min_beta=math.radians(2.0)):
        tau_m = rng.normal(0.0, 2.0, size=2)
        theta_dot = rng.normal(0.0, 1.0, size=2)
        tau_out = np.array(dauj.output_torques(*theta, *tau_m, PHI))
        output_power = float(tau_out @ _output_rates_fd(theta, theta_dot))
        assert output_power == pytest.approx(float(tau_m @ theta_dot), rel=1e-6, abs=1e-7)


def test_output_torques_invert_motor_torques_and_match_printed_4_29() -> None:
    rng = np.random.default_rng(29)
    for theta in _random_motor_configs(rng, 200, min_beta=math.radians(1.5)):
        tau_out = rng.normal(0.0, 5.0, size=2)
        tau_m = dauj.motor_torques(*theta, *tau_out, PHI)
        np.testing.assert_allclose(dauj.output_torques(*theta, *tau_m, PHI), tau_out, atol=1e-9)
        alpha, beta = dauj.motor_to_ab(*theta, PHI)
        j1 = dauj.jacobian_motor_to_ab(*theta, PHI)
        j2 = dauj.jacobian_ab_to_pitch_yaw(alpha, beta)
        printed = np.linalg.solve(j1.T @ j2.T, np.array(tau_m))  # eq. (4-29) literally
        np.testing.assert_allclose(dauj.output_torques(*theta, *tau_m, PHI), printed, atol=1e-9)


def test_output_torques_finite_and_conditioning_rises_towards_straight_wrist() -> None:
    rng = np.random.default_rng(0)
    betas = [0.3, 0.1, 3e-2, 1e-2, 3e-3, 1e-3, 1e-4, 1e-6, 1e-9, 1e-12, 0.0]
    for alpha in rng.uniform(-math.pi, math.pi, 8):
        tau_m = rng.normal(0.0, 3.0, size=2)
        conditions = []
        for beta in betas:
            theta = _motor_config_with_beta(beta, alpha)
            est = dauj.estimate_output_torques(*theta, *tau_m, PHI)
            assert math.isfinite(est.tau_pitch) and math.isfinite(est.tau_yaw)
            assert math.isfinite(est.condition_number) and est.condition_number >= 1.0
            # Bounded gain: never more than damping_condition / sigma_max times the input.
            s_max = np.linalg.svd(dauj.jacobian_motor_to_pitch_yaw(*theta, PHI))[1][0]
            bound = dauj.DAMPING_CONDITION / s_max * float(np.linalg.norm(tau_m))
            assert math.hypot(est.tau_pitch, est.tau_yaw) <= bound * (1 + 1e-9)
            assert (est.tau_pitch, est.tau_yaw) == dauj.output_torques(*theta, *tau_m, PHI)
            conditions.append(est.condition_number)
        assert all(b > a for a, b in itertools.pairwise(conditions))
        assert conditions[-1] > 1e12


def test_reliability_flag_and_damping_near_singularity() -> None:
    far = _motor_config_with_beta(math.radians(20.0), 0.7)
    near = _motor_config_with_beta(math.radians(1.0), 0.7)
    at = _motor_config_with_beta(0.0, 0.7)
    est_far = dauj.estimate_output_torques(*far, 1.0, -0.5, PHI)
    est_near = dauj.estimate_output_torques(*near, 1.0, -0.5, PHI)
    est_at = dauj.estimate_output_torques(*at, 1.0, -0.5, PHI)
    assert est_far.reliable and est_far.damping == 0.0
    assert not est_near.reliable
    assert not est_at.reliable and est_at.damping > 0.0
    assert est_far.condition_number == pytest.approx(dauj.condition_number(*far, PHI))


def test_damped_estimate_is_continuous_across_damping_threshold() -> None:
    alpha = -1.3
    previous = None
    for beta in np.geomspace(math.radians(3.0), math.radians(0.05), 400):
        est = dauj.estimate_output_torques(*_motor_config_with_beta(beta, alpha), 0.8, 0.3, PHI)
        current = np.array([est.tau_pitch, est.tau_yaw])
        if previous is not None:
            # 1 % steps in beta: the estimate (about 1/beta here) changes smoothly, no jump.
            assert np.linalg.norm(current - previous) < 0.03 * np.linalg.norm(previous)
        previous = current


def test_estimate_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="finite"):
        dauj.estimate_output_torques(0.1, 0.2, float("nan"), 0.0, PHI)
    with pytest.raises(ValueError, match="damping_condition"):
        dauj.estimate_output_torques(0.1, 0.2, 0.0, 0.0, PHI, damping_condition=1.0)


def test_motor_torques_finite_on_the_straight_wrist() -> None:
    theta = _motor_config_with_beta(0.0, 0.4)
    tau = dauj.motor_torques(*theta, 2.0, -1.0, PHI)
    assert all(math.isfinite(t) for t in tau)


# ---------------------------------------------------------------- the DAUJ in the arm


def _rz(q: float) -> np.ndarray:
    c, s = math.cos(q), math.sin(q)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(q: float) -> np.ndarray:
    c, s = math.cos(q), math.sin(q)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _chain_direction(wrist_yaw: float, wrist_pitch: float) -> np.ndarray:
    """Gripper axis of the URDF chain: yaw about +z, then pitch about -x, link +y."""
    return _rz(wrist_yaw) @ _rx(-wrist_pitch) @ np.array([0.0, 1.0, 0.0])


def test_fixed_rotation_is_a_proper_rotation_with_link_along_plus_y() -> None:
    r = dauj.R_ARM_DAUJ
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(r @ dauj.link_direction(0.0, 0.0), [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(r @ dauj.DAUJ_PITCH_AXIS, dauj.ARM_WRIST_PITCH_AXIS, atol=1e-15)
    np.testing.assert_allclose(r @ dauj.DAUJ_YAW_AXIS, dauj.ARM_WRIST_YAW_AXIS, atol=1e-15)
    assert (dauj.PITCH_SIGN, dauj.YAW_SIGN) == (1.0, 1.0)


def test_first_order_axes_follow_from_4_15() -> None:
    """A small pitch (yaw) tilts S about DAUJ_PITCH_AXIS (DAUJ_YAW_AXIS)."""
    eps = 1e-7
    z = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(
        (dauj.link_direction(eps, 0.0) - z) / eps, np.cross(dauj.DAUJ_PITCH_AXIS, z), atol=1e-6
    )
    np.testing.assert_allclose(
        (dauj.link_direction(0.0, eps) - z) / eps, np.cross(dauj.DAUJ_YAW_AXIS, z), atol=1e-6
    )


def test_single_axis_motions_match_the_urdf_chain_exactly() -> None:
    for angle in np.linspace(-LIMIT, LIMIT, 13):
        yaw_j, pitch_j = dauj.dauj_to_arm_joints(angle, 0.0)
        np.testing.assert_allclose(
            dauj.R_ARM_DAUJ @ dauj.link_direction(angle, 0.0),
            _chain_direction(yaw_j, pitch_j),
            atol=1e-12,
        )
        yaw_j, pitch_j = dauj.dauj_to_arm_joints(0.0, angle)
        np.testing.assert_allclose(
            dauj.R_ARM_DAUJ @ dauj.link_direction(0.0, angle),
            _chain_direction(yaw_j, pitch_j),
            atol=1e-12,
        )


def test_combined_motion_matches_the_urdf_chain_to_second_order() -> None:
    rng = np.random.default_rng(5)
    for pitch, yaw in rng.uniform(-LIMIT, LIMIT, size=(200, 2)):
        yaw_j, pitch_j = dauj.dauj_to_arm_joints(pitch, yaw)
        mismatch = math.acos(
            min(
                1.0,
                float(
                    dauj.R_ARM_DAUJ
                    @ dauj.link_direction(pitch, yaw)
                    @ _chain_direction(yaw_j, pitch_j)
                ),
            )
        )
        assert mismatch <= 0.5 * abs(pitch * yaw) + 1e-12
        # The chain points exactly along the DAUJ link with pitch atan(tan(delta) cos(gamma)).
        exact = _chain_direction(yaw_j, math.atan(math.tan(pitch) * math.cos(yaw)))
        np.testing.assert_allclose(
            dauj.R_ARM_DAUJ @ dauj.link_direction(pitch, yaw), exact, atol=1e-12
        )


def test_arm_joint_mapping_round_trip() -> None:
    rng = np.random.default_rng(7)
    for pitch, yaw in rng.uniform(-1.0, 1.0, size=(20, 2)):
        assert dauj.arm_joints_to_dauj(*dauj.dauj_to_arm_joints(pitch, yaw)) == (pitch, yaw)
