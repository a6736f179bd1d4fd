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
    assert {t.child for t in static} == {j.child for j in joints if j.kind == "fixed"}
    # each child frame has one parent: a tree, rooted at mrr_base
    children = [t.child for t in static + moving]
    assert len(children) == len(set(children)) and links.root == "mrr_base"
    # fixed transforms hold at any joint position
    links.moving({name: 0.4 for name in links.joint_names})
    for joint, fixed in zip(links.fixed, static, strict=True):
        now = links._relative(joint)
        np.testing.assert_allclose(matrix(now), matrix(fixed), atol=1e-12)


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


def test_unconnected_frames_are_reported() -> None:
    a = Transform("world", "a", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    b = Transform("other", "b", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    with pytest.raises(DescriptionError, match="not connected"):
        chain([a, b], "a", "b")
