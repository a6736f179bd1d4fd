"""The URDF-built arm model against the thesis's own equations (ch. 3.2-3.3)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from mrr_supervisor.exceptions import DimensionError, FrameNotFound, JointNotFound
from mrr_supervisor.model import STANDARD_GRAVITY, ArmModel

from mrr_supervisor import thesis_kinematics as tk

ARM_JOINTS = ("waist", "shoulder", "elbow", "wrist_yaw", "wrist_pitch", "gripper_roll")
DESCRIPTIONS = ["thesis_urdf", "synthetic_urdf"]


@pytest.fixture(params=DESCRIPTIONS)
def arm(request: pytest.FixtureRequest) -> ArmModel:
    return ArmModel(request.getfixturevalue(request.param), require_wrist=True)


def random_configurations(model: ArmModel, n: int, seed: int) -> np.ndarray:
    """Seeded configurations inside the joint limits (capped at +-pi)."""
    rng = np.random.default_rng(seed)
    lo = np.maximum(model.lower_limits, -np.pi)
    hi = np.minimum(model.upper_limits, np.pi)
    return rng.uniform(lo, hi, size=(n, model.dof))


def test_chain_is_the_six_thesis_joints(arm: ArmModel) -> None:
    assert arm.joint_names == ARM_JOINTS


def test_synthetic_extras_are_locked_out(synthetic_urdf: str) -> None:
    full = pin.buildModelFromXML(synthetic_urdf)
    assert "cart_slide" in full.names and "finger_joint" in full.names
    arm = ArmModel(synthetic_urdf)
    assert arm.joint_names == ARM_JOINTS
    assert arm.model.nq == 6


def test_wrist_center_matches_3_39(arm: ArmModel) -> None:
    for q in random_configurations(arm, 40, seed=1):
        p_model = arm.wrist_pose(q)[:3, 3]
        np.testing.assert_allclose(p_model, tk.wrist_center_position(q), atol=1e-9)


def test_zero_pose_is_the_reference_configuration_3_1(arm: ArmModel) -> None:
    q0 = np.zeros(arm.dof)
    np.testing.assert_allclose(arm.wrist_pose(q0), tk.reference_pose(0.0), atol=1e-12)
    np.testing.assert_allclose(arm.tool_pose(q0), tk.reference_pose(0.2), atol=1e-12)


def test_tool_pose_matches_3_39_orientation_and_gripper_offset(arm: ArmModel) -> None:
    for q in random_configurations(arm, 40, seed=2):
        g = arm.tool_pose(q)
        R = tk.orientation(q)
        np.testing.assert_allclose(g[:3, :3], R, atol=1e-9)
        np.testing.assert_allclose(
            g[:3, 3], tk.wrist_center_position(q) + R @ [0.0, 0.2, 0.0], atol=1e-9
        )


def test_closed_form_3_39_agrees_with_the_product_of_exponentials_3_38() -> None:
    rng = np.random.default_rng(3)
    for q in rng.uniform(-np.pi, np.pi, size=(50, 6)):
        g = tk.forward_kinematics_poe(q)
        np.testing.assert_allclose(g[:3, :3], tk.orientation(q), atol=1e-12)
        np.testing.assert_allclose(g[:3, 3], tk.wrist_center_position(q), atol=1e-12)


def test_spatial_jacobian_matches_3_63_to_3_70(arm: ArmModel) -> None:
    for q in random_configurations(arm, 40, seed=4):
        J = arm.spatial_jacobian(q)
        np.testing.assert_allclose(J, tk.spatial_jacobian_closed_form(q), atol=1e-9)
        np.testing.assert_allclose(J, tk.spatial_jacobian_inspection(q), atol=1e-9)
        np.testing.assert_allclose(J, tk.spatial_jacobian_poe(q), atol=1e-9)


def test_check_3_71_point_velocity_from_the_spatial_jacobian(arm: ArmModel) -> None:
    """(J_st^s theta_dot)^ p(theta) = p_dot(theta), with p_dot by central differences of (3-39)."""
    rng = np.random.default_rng(5)
    h = 1e-6
    for q in random_configurations(arm, 25, seed=6):
        qdot = rng.normal(size=arm.dof)
        twist = arm.spatial_jacobian(q) @ qdot
        p_dot = (
            tk.wrist_center_position(q + h * qdot) - tk.wrist_center_position(q - h * qdot)
        ) / (2 * h)
        np.testing.assert_allclose(
            tk.point_velocity(twist, tk.wrist_center_position(q)), p_dot, atol=1e-7
        )
        # The same twist moves the grasp point as the model's own forward kinematics says.
        tool_dot = (arm.tool_pose(q + h * qdot)[:3, 3] - arm.tool_pose(q - h * qdot)[:3, 3]) / (
            2 * h
        )
        np.testing.assert_allclose(
            tk.point_velocity(twist, arm.tool_pose(q)[:3, 3]), tool_dot, atol=1e-7
        )


def test_body_jacobian_is_the_adjoint_of_the_spatial_one_and_the_pose_derivative(
    arm: ArmModel,
) -> None:
    h = 1e-6
    for q in random_configurations(arm, 20, seed=7):
        g = arm.tool_pose(q)
        Jb = arm.body_jacobian(q)
        np.testing.assert_allclose(
            Jb, tk.adjoint(tk.inverse_transform(g)) @ tk.spatial_jacobian_poe(q), atol=1e-9
        )
        for i in range(arm.dof):
            dq = np.zeros(arm.dof)
            dq[i] = h
            g_plus = tk.inverse_transform(g) @ arm.tool_pose(q + dq)
            g_minus = tk.inverse_transform(g) @ arm.tool_pose(q - dq)
            xi = (pin.log6(pin.SE3(g_plus)).vector - pin.log6(pin.SE3(g_minus)).vector) / (2 * h)
            np.testing.assert_allclose(Jb[:, i], xi, atol=1e-6)


def test_evaluate_agrees_with_the_single_queries(arm: ArmModel) -> None:
    for q in random_configurations(arm, 5, seed=8):
        sample = arm.evaluate(q)
        np.testing.assert_allclose(sample.tool_pose, arm.tool_pose(q), atol=1e-12)
        np.testing.assert_allclose(sample.wrist_pose, arm.wrist_pose(q), atol=1e-12)
        np.testing.assert_allclose(sample.body_jacobian, arm.body_jacobian(q), atol=1e-12)
        np.testing.assert_allclose(sample.spatial_jacobian, arm.spatial_jacobian(q), atol=1e-12)
        np.testing.assert_allclose(sample.gravity, arm.gravity(q), atol=1e-12)


def test_arrays_handed_out_are_the_callers_own(arm: ArmModel) -> None:
    """No returned array shares memory with Pinocchio's data or the model's cached limits."""
    q1, q2 = random_configurations(arm, 2, seed=9)
    sample = arm.evaluate(q1)
    kept = {name: getattr(sample, name).copy() for name in ("body_jacobian", "gravity")}
    single = {"gravity": arm.gravity(q1), "body_jacobian": arm.body_jacobian(q1)}
    single_kept = {name: value.copy() for name, value in single.items()}
    arm.evaluate(q2), arm.gravity(q2), arm.body_jacobian(q2)
    for name, value in kept.items():
        np.testing.assert_array_equal(getattr(sample, name), value)
        np.testing.assert_array_equal(single[name], single_kept[name])
    for name in ("lower_limits", "upper_limits", "velocity_limits", "effort_limits"):
        before = getattr(arm, name).copy()
        getattr(arm, name)[:] = 0.0
        np.testing.assert_array_equal(getattr(arm, name), before)


def independent_potential_energy(arm: ArmModel, q: np.ndarray) -> float:
    """Sum of m_i * g0 * z_com_i over the links, from the link placements alone, J."""
    model, data = arm.model, arm.data
    pin.forwardKinematics(model, data, arm._pin_q(q))
    energy = 0.0
    for jid in range(1, model.njoints):
        inertia = model.inertias[jid]
        com_world = data.oMi[jid].act(inertia.lever)
        energy += inertia.mass * STANDARD_GRAVITY * com_world[2]
    return energy


def test_gravity_is_the_gradient_of_the_potential_energy(arm: ArmModel) -> None:
    h = 1e-6
    for q in random_configurations(arm, 20, seed=9):
        grad = np.zeros(arm.dof)
        for i in range(arm.dof):
            dq = np.zeros(arm.dof)
            dq[i] = h
            grad[i] = (
                independent_potential_energy(arm, q + dq)
                - independent_potential_energy(arm, q - dq)
            ) / (2 * h)
        np.testing.assert_allclose(arm.gravity(q), grad, atol=1e-6)


def test_gravity_loads_the_shoulder_when_the_arm_is_horizontal(arm: ArmModel) -> None:
    """At the zero pose the links hang off the shoulder along +y; gravity pulls them down, so
    holding them needs a torque about -x that lifts them: g_shoulder < 0 about the -x axis."""
    g = arm.gravity(np.zeros(arm.dof))
    assert g[1] < -5.0  # several kg at up to 0.96 m: well over 5 N·m
    assert abs(g[0]) < 1e-9  # the waist axis is vertical: gravity does no work on it


def test_continuous_waist_gives_the_same_kinematics(
    synthetic_urdf: str, continuous_waist_urdf: str
) -> None:
    bounded = ArmModel(synthetic_urdf)
    unbounded = ArmModel(continuous_waist_urdf)
    assert unbounded.model.nq == 7 and unbounded.model.nv == 6
    assert np.isinf(unbounded.limits[0].upper)
    for q in random_configurations(bounded, 10, seed=10):
        np.testing.assert_allclose(unbounded.tool_pose(q), bounded.tool_pose(q), atol=1e-12)
        np.testing.assert_allclose(unbounded.body_jacobian(q), bounded.body_jacobian(q), atol=1e-12)
        np.testing.assert_allclose(unbounded.gravity(q), bounded.gravity(q), atol=1e-12)


def test_printed_forms_named_in_the_errata_are_wrong() -> None:
    """The corrections in thesis_kinematics.ERRATA are needed: the printed forms disagree."""
    q = np.array([0.3, -0.7, 0.9, 0.4, -0.5, 0.2])
    c1, s1 = np.cos(q[0]), np.sin(q[0])
    s2 = np.sin(q[1])
    l0, l1 = 0.62, 0.38
    J = tk.spatial_jacobian_poe(q)
    printed_3_65_y = -c1 * l0 - c1 * s2 * l1  # as printed (second form)
    assert abs(printed_3_65_y - J[1, 2]) > 1e-2
    assert abs((-c1 * l0 + c1 * s2 * l1) - J[1, 2]) < 1e-12
    printed_elbow2_ks22 = -l1 * c1  # App. B elbow2.m
    assert abs(printed_elbow2_ks22 - J[1, 1]) > 1e-2
    assert abs(-l0 * c1 - J[1, 1]) < 1e-12
    assert abs(s1) > 0  # the configuration is generic


def test_errors_explain(arm: ArmModel, synthetic_urdf: str) -> None:
    with pytest.raises(FrameNotFound, match="frame 'no_such_frame'"):
        ArmModel(synthetic_urdf, tool_frame="no_such_frame")
    with pytest.raises(DimensionError, match="has 5 entries; the arm has 6"):
        arm.tool_pose(np.zeros(5))
    with pytest.raises(JointNotFound, match="arm joints: waist"):
        arm.joint_index("knee")


def test_limits_come_from_the_description(arm: ArmModel) -> None:
    assert np.all(arm.effort_limits > 0) and np.all(np.isfinite(arm.effort_limits))
    assert np.all(arm.velocity_limits > 0)
    shoulder = arm.limits[arm.joint_index("shoulder")]
    assert shoulder.lower < 0 < shoulder.upper
