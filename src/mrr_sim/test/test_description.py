"""Tests of the robot description (urdf/, package mrr_description).

The forward kinematics the URDF must reproduce is computed here independently, by the product
of exponentials (3-38) with the twists of (3-2)..(3-9) from the thesis's numbers.
"""

from __future__ import annotations

import math
import tempfile
import textwrap
from pathlib import Path

import mrr_description
import numpy as np
import pinocchio as pin
import pybullet as pb
import pytest
from mrr_description import AssemblyError, UnknownAssembly

L0, L1, L2, GRIPPER = 0.620, 0.380, 0.380, 0.200
THESIS_JOINTS = ["waist", "shoulder", "elbow", "wrist_yaw", "wrist_pitch", "gripper_roll"]
# (3-3) and (3-53): axis w_i and a point q_i on it.
THESIS_AXES = [(0, 0, 1), (-1, 0, 0), (-1, 0, 0), (0, 0, 1), (-1, 0, 0), (0, 1, 0)]
THESIS_POINTS = [(0, 0, L0), (0, 0, L0), (0, L1, L0)] + [(0, L1 + L2, L0)] * 3
DEG = math.pi / 180.0
# Ranges of thesis 6.2 (waist: 360 deg of travel, centred on the zero pose).
THESIS_LIMITS = {
    "waist": (-180 * DEG, 180 * DEG),
    "shoulder": (-120 * DEG, 120 * DEG),
    "elbow": (-120 * DEG, 120 * DEG),
    "wrist_yaw": (-30 * DEG, 30 * DEG),
    "wrist_pitch": (-30 * DEG, 30 * DEG),
}
# Moving mass on each joint's own link group, 5.4.1: MRR2 joint 1.5 kg + MRR2 link 0.5 kg;
# elbow joint 1.5 kg + wrist tube 1.3 kg; spherical wrist 1.2 kg split over the two DAUJ links.
THESIS_MASSES = {"shoulder": 2.0, "elbow": 2.8, "wrist_yaw": 0.6, "wrist_pitch": 0.6}


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]], dtype=float)


def _twist_exp(w: tuple, q: tuple, theta: float) -> np.ndarray:
    """exp(xi^ theta) for a pure rotation about axis w through q, eqs. (3-2), (3-11), (3-12)."""
    w = np.asarray(w, dtype=float)
    q = np.asarray(q, dtype=float)
    v = -np.cross(w, q)
    W = _hat(w)
    R = np.eye(3) + W * math.sin(theta) + W @ W * (1 - math.cos(theta))
    p = (np.eye(3) - R) @ np.cross(w, v) + np.outer(w, w) @ v * theta
    g = np.eye(4)
    g[:3, :3], g[:3, 3] = R, p
    return g


def _poe(axes: list, points: list, theta: np.ndarray, g0: np.ndarray) -> np.ndarray:
    """g_st(theta) = exp(xi_1 theta_1) ... exp(xi_n theta_n) g_st(0), eq. (3-38)."""
    g = np.eye(4)
    for w, q, t in zip(axes, points, theta, strict=True):
        g = g @ _twist_exp(w, q, t)
    return g @ g0


def _translation(p: tuple) -> np.ndarray:
    g = np.eye(4)
    g[:3, 3] = p
    return g


def _random_poses(assembly: mrr_description.Assembly, count: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    lower = np.array([j.lower for j in assembly.joints])
    upper = np.array([j.upper for j in assembly.joints])
    return [rng.uniform(lower, upper) for _ in range(count)]


@pytest.fixture(scope="module")
def thesis_urdf() -> str:
    return mrr_description.load("thesis_arm")


@pytest.fixture(scope="module")
def thesis() -> mrr_description.Assembly:
    return mrr_description.get_assembly("thesis_arm")


@pytest.fixture(scope="module")
def bullet():
    client = pb.connect(pb.DIRECT)
    yield client
    pb.disconnect(client)


def _load_bullet(client: int, urdf: str) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "arm.urdf"
        path.write_text(urdf)
        return pb.loadURDF(str(path), useFixedBase=True, physicsClientId=client)


def _bullet_index(client: int, body: int) -> dict[str, tuple[int, str, str]]:
    """joint name -> (index, child link name, parent joint name); links by name too."""
    out = {}
    for i in range(pb.getNumJoints(body, physicsClientId=client)):
        info = pb.getJointInfo(body, i, physicsClientId=client)
        out[info[1].decode()] = (i, info[12].decode(), info[16])
    return out


def test_both_assemblies_are_listed_and_generate():
    names = mrr_description.list_assemblies()
    assert {"thesis_arm", "three_module"} <= set(names)
    for name in ("thesis_arm", "three_module"):
        urdf = mrr_description.load(name)
        assert urdf.lstrip().startswith("<?xml")
        assert f'<robot name="{name}"' in urdf
        assert "xacro:" not in urdf  # every macro expanded


def test_spherical_variant_drives_each_wrist_joint_by_its_own_module(thesis):
    """thesis_arm_spherical: the thesis's rigid spherical wrist (3.4, 5.4) in place of the DAUJ,
    with the same kinematics and CAN node ids; yaw and pitch each an MRR2 module over +-120 deg."""
    arm = mrr_description.get_assembly("thesis_arm_spherical")
    assert arm.joint_names == thesis.joint_names
    assert arm.frame_positions == thesis.frame_positions
    for a, b in zip(arm.joints, thesis.joints, strict=True):
        assert (a.axis, a.position) == (b.axis, b.position), a.name
    wrist = {j.name: j for j in arm.joints if j.module == "wrist"}
    assert set(wrist) == {"wrist_yaw", "wrist_pitch"}
    for name, joint in wrist.items():
        assert joint.can_modules == (name,)
        assert (joint.lower, joint.upper) == pytest.approx((-math.radians(120), math.radians(120)))
        module = arm.can_module(name)
        assert module.joints == (name,) and module.module_class == "mrr2"
    ids = {m.name: m.node_id for m in arm.can_modules}
    assert (ids["wrist_yaw"], ids["wrist_pitch"]) == (
        thesis.can_module("wrist_m1").node_id,
        thesis.can_module("wrist_m3").node_id,
    )
    assert "wrist_m1" not in ids


def test_unknown_assembly_lists_the_available_ones():
    with pytest.raises(UnknownAssembly) as info:
        mrr_description.load("no_such_arm")
    assert "thesis_arm" in str(info.value) and "three_module" in str(info.value)


def test_thesis_metadata(thesis):
    assert thesis.base_frame == "mrr_base"
    assert thesis.joint_names == THESIS_JOINTS
    assert thesis.can_module_names == [
        "waist", "shoulder", "elbow", "wrist_m1", "wrist_m3", "gripper_roll",
    ]  # fmt: skip
    ids = [m.node_id for m in thesis.can_modules]
    assert len(set(ids)) == len(ids) and all(1 <= i <= 127 for i in ids)
    assert thesis.can_module("wrist_m1").joints == ("wrist_yaw", "wrist_pitch")
    assert thesis.joint("wrist_pitch").can_modules == ("wrist_m1", "wrist_m3")
    # Large modules (150 N*m, 2.2.2) at waist and shoulder, MRR2 modules (Table 6-1) beyond.
    assert [thesis.joint(n).module_type for n in THESIS_JOINTS[:3]] == ["mrr_large"] * 2 + ["mrr2"]
    assert [m.module_class for m in thesis.can_modules] == ["large"] * 2 + ["mrr2"] * 4
    assert thesis.joint("shoulder").rated_torque == pytest.approx(150.0)
    assert thesis.frame_positions["wrist_center"] == pytest.approx((0, L1 + L2, L0))
    assert thesis.frame_positions["tool"] == pytest.approx((0, L1 + L2 + GRIPPER, L0))
    for name, (lo, hi) in THESIS_LIMITS.items():
        assert thesis.joint(name).lower == pytest.approx(lo)
        assert thesis.joint(name).upper == pytest.approx(hi)
    for name, w, q in zip(THESIS_JOINTS, THESIS_AXES, THESIS_POINTS, strict=True):
        joint = thesis.joint(name)
        assert np.allclose(joint.axis, w)
        # q_i is a point on the axis: the offset from the declared origin is along w.
        assert np.allclose(np.cross(np.subtract(joint.position, q), w), 0.0, atol=1e-12)
    assert {"wrist_center", "tool"} <= set(thesis.frames)
    with pytest.raises(mrr_description.UnknownJoint, match="waist"):
        thesis.joint("knee")


def test_pinocchio_model(thesis, thesis_urdf):
    model = pin.buildModelFromXML(thesis_urdf)
    assert list(model.names)[1:] == THESIS_JOINTS
    assert model.nq == model.nv == 6
    for name, (lo, hi) in THESIS_LIMITS.items():
        idx = model.getJointId(name) - 1
        assert model.lowerPositionLimit[idx] == pytest.approx(lo)
        assert model.upperPositionLimit[idx] == pytest.approx(hi)
    for joint in thesis.joints:
        idx = model.getJointId(joint.name) - 1
        assert model.effortLimit[idx] == pytest.approx(joint.rated_torque)
    for name, mass in THESIS_MASSES.items():
        assert model.inertias[model.getJointId(name)].mass == pytest.approx(mass)
    # The wrist centre carries 1.2 kg of wrist (5.4.1): its links' centres of mass sit on it.
    for name in ("wrist_yaw", "wrist_pitch"):
        assert np.allclose(model.inertias[model.getJointId(name)].lever, 0.0)


def test_pybullet_model(thesis, thesis_urdf, bullet):
    body = _load_bullet(bullet, thesis_urdf)
    index = _bullet_index(bullet, body)
    revolute = [
        n for n, (i, _, _) in index.items()
        if pb.getJointInfo(body, i, physicsClientId=bullet)[2] == pb.JOINT_REVOLUTE
    ]  # fmt: skip
    assert revolute == THESIS_JOINTS
    for joint in thesis.joints:
        info = pb.getJointInfo(body, index[joint.name][0], physicsClientId=bullet)
        assert info[8] == pytest.approx(joint.lower) and info[9] == pytest.approx(joint.upper)
        assert info[10] == pytest.approx(joint.rated_torque)
    links = {child: i for i, child, _ in index.values()}
    link_mass = {
        name: pb.getDynamicsInfo(body, i, physicsClientId=bullet)[0] for name, i in links.items()
    }
    assert link_mass["shoulder_link"] + link_mass["shoulder_tube"] == pytest.approx(2.0)
    assert link_mass["elbow_link"] + link_mass["elbow_tube"] == pytest.approx(2.8)
    assert link_mass["wrist_yaw_link"] + link_mass["wrist_pitch_link"] == pytest.approx(1.2)
    assert link_mass["cart"] > 0.0
    pb.removeBody(body, physicsClientId=bullet)


def _thesis_reference(theta: np.ndarray) -> dict[str, np.ndarray]:
    g_wrist = _poe(THESIS_AXES, THESIS_POINTS, theta, _translation((0, L1 + L2, L0)))  # (3-1)
    return {"wrist_center": g_wrist, "tool": g_wrist @ _translation((0, GRIPPER, 0))}


def test_thesis_reference_matches_closed_form():
    # The independent PoE agrees with the thesis's own closed form of the wrist centre (3-39).
    rng = np.random.default_rng(7)
    for _ in range(5):
        t = rng.uniform(-1.5, 1.5, 6)
        p = _thesis_reference(t)["wrist_center"][:3, 3]
        reach = L1 * math.cos(t[1]) + L2 * math.cos(t[1] + t[2])
        expected = [
            -math.sin(t[0]) * reach,
            math.cos(t[0]) * reach,
            L0 - L1 * math.sin(t[1]) - L2 * math.sin(t[1] + t[2]),
        ]
        assert np.allclose(p, expected, atol=1e-12)


def test_frames_at_zero_pose_follow_the_conventions(thesis_urdf):
    model = pin.buildModelFromXML(thesis_urdf)
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(model.nq))
    wrist = data.oMf[model.getFrameId("wrist_center")]
    tool = data.oMf[model.getFrameId("tool")]
    assert np.allclose(wrist.translation, [0, L1 + L2, L0], atol=1e-12)
    assert np.allclose(tool.translation, [0, L1 + L2 + GRIPPER, L0], atol=1e-12)
    assert np.allclose(wrist.rotation, np.eye(3)) and np.allclose(tool.rotation, np.eye(3))
    # Frame mrr_base is the root, on the waist axis at ground level.
    assert np.allclose(data.oMf[model.getFrameId("mrr_base")].homogeneous, np.eye(4))


def test_pinocchio_frames_match_product_of_exponentials(thesis, thesis_urdf):
    model = pin.buildModelFromXML(thesis_urdf)
    data = model.createData()
    for theta in [np.zeros(6), *_random_poses(thesis, 20, seed=1)]:
        pin.framesForwardKinematics(model, data, theta)
        for frame, g in _thesis_reference(theta).items():
            assert np.allclose(data.oMf[model.getFrameId(frame)].homogeneous, g, atol=1e-9)


def test_pybullet_frames_match_product_of_exponentials(thesis, thesis_urdf, bullet):
    body = _load_bullet(bullet, thesis_urdf)
    index = _bullet_index(bullet, body)
    links = {child: i for i, child, _ in index.values()}
    for theta in [np.zeros(6), *_random_poses(thesis, 10, seed=2)]:
        for name, value in zip(THESIS_JOINTS, theta, strict=True):
            pb.resetJointState(body, index[name][0], value, physicsClientId=bullet)
        for frame, g in _thesis_reference(theta).items():
            state = pb.getLinkState(
                body, links[frame], computeForwardKinematics=True, physicsClientId=bullet
            )
            R = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            assert np.allclose(state[4], g[:3, 3], atol=1e-6)
            assert np.allclose(R, g[:3, :3], atol=1e-6)
    pb.removeBody(body, physicsClientId=bullet)


def test_three_module_arm(bullet):
    arm = mrr_description.get_assembly("three_module")
    assert arm.joint_names == ["waist", "shoulder", "elbow"]
    assert [m.node_id for m in arm.can_modules] == [1, 2, 3]
    # Its base module is the large joint: 150 N*m (thesis 2.2.2), friction of Table 2-1.
    assert arm.can_module("waist").rated_torque == pytest.approx(150.0)
    assert arm.can_module("waist").module_class == "large"
    urdf = arm.urdf()
    model = pin.buildModelFromXML(urdf)
    assert list(model.names)[1:] == arm.joint_names
    assert model.inertias[model.getJointId("elbow")].mass == pytest.approx(2.0)
    body = _load_bullet(bullet, urdf)
    index = _bullet_index(bullet, body)
    revolute = [
        n for n, (i, _, _) in index.items()
        if pb.getJointInfo(body, i, physicsClientId=bullet)[2] == pb.JOINT_REVOLUTE
    ]  # fmt: skip
    assert revolute == arm.joint_names
    pb.removeBody(body, physicsClientId=bullet)
    # The tool at the end of the elbow tube, by PoE with the declared axes and joint points.
    data = model.createData()
    elbow = np.array(arm.joint("elbow").position)
    g0 = _translation(elbow + np.array([0, 0.380, 0]))
    axes = [j.axis for j in arm.joints]
    points = [j.position for j in arm.joints]
    for theta in _random_poses(arm, 5, seed=3):
        pin.framesForwardKinematics(model, data, theta)
        g = _poe(axes, points, theta, g0)
        assert np.allclose(data.oMf[model.getFrameId("tool")].homogeneous, g, atol=1e-9)


def test_a_new_assembly_needs_no_code(tmp_path):
    path = tmp_path / "two_link.yaml"
    path.write_text(
        textwrap.dedent(
            """
            name: two_link
            modules:
              - {type: pedestal, name: post, height: 0.5}
              - {type: mrr2, name: j1, can_node_id: 11, axis: [0, 0, 1], tube: [0.3, 0, 0]}
              - {type: mrr2, name: j2, can_node_id: 12, axis: [0, 1, 0], tube: [0.2, 0, 0]}
              - {type: tool_frame, name: tool}
            """
        )
    )
    arm = mrr_description.get_assembly(str(path))
    assert arm.joint_names == ["j1", "j2"]
    model = pin.buildModelFromXML(arm.urdf())
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.array([math.pi / 2, 0.0]))
    assert np.allclose(data.oMf[model.getFrameId("tool")].translation, [0, 0.5, 0.5], atol=1e-12)


@pytest.mark.parametrize(
    ("modules", "message"),
    [
        ("- {type: warp_drive, name: x}", "unknown type 'warp_drive'"),
        ("- {type: mrr2, name: a, axis: [0, 0, 1], tube: [0, 0, 1]}", "can_node_id"),
        ("- {type: mrr2, name: a, can_node_id: 1, axis: [0, 0], tube: [0, 0, 1]}", "axis"),
        (
            "- {type: mrr2, name: a, can_node_id: 1, axis: [0, 0, 1], tube: [0, 0, 1]}\n"
            "- {type: mrr2, name: b, can_node_id: 1, axis: [0, 0, 1], tube: [0, 0, 1]}",
            "duplicate CAN node id",
        ),
        (
            "- type: spherical_wrist\n"
            "  name: w\n"
            "  yaw: {name: y, axis: [0, 0, 1], can_node_id: 4}\n"
            "  pitch: {name: p, axis: [-1, 0, 0], can_node_id: 5}\n"
            "  motors: [{name: m1, can_node_id: 6}, {name: m3, can_node_id: 7}]",
            "a spherical_wrist has no 'motors'",
        ),
        (
            "- type: spherical_wrist\n"
            "  name: w\n"
            "  yaw: {name: y, axis: [0, 0, 1], can_node_id: 4}\n"
            "  pitch: {name: p, axis: [-1, 0, 0]}",
            "can_node_id",
        ),
    ],
)
def test_malformed_assemblies_explain(tmp_path, modules, message):
    path = tmp_path / "bad.yaml"
    path.write_text("modules:\n" + textwrap.indent(modules, "  ") + "\n")
    with pytest.raises(AssemblyError, match=message):
        mrr_description.get_assembly(str(path))
