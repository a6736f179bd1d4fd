"""Link transforms from the URDF (mrr_bringup.frames) against the supervisor's Pinocchio model."""

from __future__ import annotations

import math

import mrr_description
import numpy as np
import pytest
from mrr_bringup.frames import (
    DescriptionError,
    LinkTransforms,
    Transform,
    cart_transform,
    chain,
    door_transform,
    matrix,
    parse_joints,
)
from mrr_supervisor.model import ArmModel


@pytest.mark.parametrize("assembly", ["thesis_arm", "thesis_arm_spherical"])
def test_chained_link_transforms_give_the_models_tool_pose(assembly: str, rng) -> None:
    urdf = mrr_description.get_assembly(assembly).urdf()
    links, model = LinkTransforms(urdf), ArmModel(urdf)
    assert set(links.joint_names) == set(model.joint_names)
    for _ in range(20):
        q = rng.uniform(model.lower_limits, model.upper_limits)
        tree = links.static() + links.moving(dict(zip(model.joint_names, q, strict=True)))
        np.testing.assert_allclose(chain(tree, "mrr_base", "tool"), model.tool_pose(q), atol=1e-9)
        np.testing.assert_allclose(
            chain(tree, "mrr_base", "wrist_center"), model.wrist_pose(q), atol=1e-9
        )


def test_every_urdf_joint_is_one_transform_fixed_ones_static() -> None:
    urdf = mrr_description.get_assembly("thesis_arm").urdf()
    joints = parse_joints(urdf)
    links = LinkTransforms(urdf)
    static, moving = links.static(), links.moving()
    assert len(static) + len(moving) == len(joints)
    # the cart is the mobile base: the URDF's mrr_base -> cart is published as cart -> mrr_base
    fixed = {(j.parent, j.child) for j in joints if j.kind == "fixed"}
    assert ("mrr_base", "cart") in fixed and links.base_frame == "cart"
    assert {(t.parent, t.child) for t in static} == fixed - {("mrr_base", "cart")} | {
        ("cart", "mrr_base")
    }
    # each child frame has one parent: a tree, rooted at the cart (world above it)
    children = [t.child for t in static + moving]
    assert len(children) == len(set(children)) and links.root == "mrr_base"
    assert "cart" not in children
    # the fixed transforms are the ones Pinocchio gives at any joint position
    _check_against_pinocchio(urdf, {name: 0.4 for name in links.joint_names})


def _check_against_pinocchio(urdf: str, positions: dict[str, float]) -> None:
    """Every joint's transform equals oMf[parent]^-1 oMf[child] of Pinocchio's full model."""
    import pinocchio as pin

    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    q = pin.neutral(model)
    for name, value in positions.items():
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 2:
            q[joint.idx_q : joint.idx_q + 2] = (math.cos(value), math.sin(value))
        else:
            q[joint.idx_q] = value
    pin.framesForwardKinematics(model, data, q)
    links = LinkTransforms(urdf)
    for t in links.static() + links.moving(positions):
        expected = data.oMf[model.getFrameId(t.parent)].actInv(data.oMf[model.getFrameId(t.child)])
        np.testing.assert_allclose(matrix(t), expected.homogeneous, atol=1e-12, err_msg=t.child)


def test_revolute_continuous_and_prismatic_joints_on_any_axis(rng) -> None:
    urdf = """<robot name="r"><link name="a"/><link name="b"/><link name="c"/><link name="d"/>
      <link name="e"/>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
        <origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.1"/><axis xyz="0 1 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/>
        <origin xyz="0 0 0.5" rpy="0.5 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="j3" type="continuous"><parent link="c"/><child link="d"/>
        <origin xyz="0.2 0 0" rpy="0 0 1.0"/></joint>
      <joint name="f" type="fixed"><parent link="d"/><child link="e"/>
        <origin xyz="0 0.1 0" rpy="0 0.4 0"/></joint></robot>"""
    for _ in range(10):
        values = rng.uniform(-2.0, 2.0, 3)
        _check_against_pinocchio(urdf, {"j1": values[0], "j2": 0.3 * values[1], "j3": values[2]})


def test_unknown_joint_names_are_ignored_and_missing_ones_kept() -> None:
    links = LinkTransforms(mrr_description.get_assembly("thesis_arm").urdf())
    first = links.moving({"waist": 0.3})
    again = links.moving({"door_hinge": 1.0})  # not a joint of the arm
    assert first == again
    waist = next(t for t in first if t.child == "waist_link")
    assert math.isclose(2 * math.atan2(waist.rotation[2], waist.rotation[3]), 0.3, abs_tol=1e-9)


def test_a_joint_state_with_mismatched_lists_is_refused() -> None:
    links = LinkTransforms(mrr_description.get_assembly("thesis_arm").urdf())
    with pytest.raises(DescriptionError, match="2 names but 1 positions"):
        links.positions_from(["waist", "elbow"], [0.1])


def test_bad_descriptions_are_refused_with_the_reason() -> None:
    with pytest.raises(DescriptionError, match="not valid XML"):
        LinkTransforms("<robot")
    with pytest.raises(DescriptionError, match="lacks a parent or child"):
        parse_joints(
            '<robot name="r"><joint name="j" type="fixed"><parent link="a"/></joint></robot>'
        )


def test_cart_and_door_frames() -> None:
    cart = cart_transform((1.0, 2.0, 0.0), (0.0, 0.0, math.sin(0.25), math.cos(0.25)))
    np.testing.assert_allclose(matrix(cart)[:2, 0], [math.cos(0.5), math.sin(0.5)], atol=1e-12)
    # the knob of a door opened by rho lies at (r sin rho, r cos rho) (mrr_sim.door)
    rho, r = math.radians(20.0), 0.8
    knob = Transform("door", "knob", (0.0, r, 1.0), (0.0, 0.0, 0.0, 1.0))
    pose = chain([door_transform(rho), knob], "world", "knob")
    np.testing.assert_allclose(pose[:3, 3], [r * math.sin(rho), r * math.cos(rho), 1.0], atol=1e-12)
    with pytest.raises(DescriptionError, match="not a finite pose"):
        cart_transform((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))


def test_the_cart_is_the_mobile_base_between_world_and_mrr_base() -> None:
    """world -> cart from the sim's pose of mrr_base, through the URDF's cart offset."""
    base = '<robot name="r"><link name="base"/><link name="cart"/><link name="arm"/>'
    cart_joint = (
        '<joint name="c" type="fixed"><parent link="base"/><child link="cart"/>'
        '<origin xyz="0.1 -0.2 0.3" rpy="0 0 0.5"/></joint>'
    )
    arm_joint = (
        '<joint name="a" type="revolute"><parent link="cart"/><child link="arm"/>'
        '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    )
    links = LinkTransforms(base + cart_joint + arm_joint + "</robot>")
    pose_of_base = ((1.0, 2.0, 0.0), (0.0, 0.0, math.sin(0.25), math.cos(0.25)))
    world_cart = links.base_transform(*pose_of_base)
    assert (world_cart.parent, world_cart.child) == ("world", "cart")
    tree = [world_cart, *links.static(), *links.moving({"a": 0.3})]
    # mrr_base (here "base") sits where the sim says, the cart at the URDF's offset from it
    np.testing.assert_allclose(
        chain(tree, "world", "base"), matrix(cart_transform(*pose_of_base)), atol=1e-12
    )
    offset = chain(tree, "base", "cart")
    np.testing.assert_allclose(offset[:3, 3], [0.1, -0.2, 0.3], atol=1e-12)
    assert math.isclose(math.atan2(offset[1, 0], offset[0, 0]), 0.5, abs_tol=1e-12)
    # a mobile base that is not in the URDF: world holds the root
    plain = LinkTransforms(base + cart_joint + arm_joint + "</robot>", mobile_base="nothing")
    assert plain.base_frame == "base" and plain.base_transform(*pose_of_base).child == "base"
    assert ("base", "cart") in {(t.parent, t.child) for t in plain.static()}


def test_unconnected_frames_are_reported() -> None:
    a = Transform("world", "a", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    b = Transform("other", "b", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    with pytest.raises(DescriptionError, match="not connected"):
        chain([a, b], "a", "b")
