"""The two placement criteria of thesis 5.4.2 (``mrr_supervisor.placement``), by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mrr_supervisor.force_control import door_pull_wrench
from mrr_supervisor.model import ArmModel
from mrr_supervisor.placement import MRR_JOINTS, rank, ranking_text, torque_figures

#: One revolute joint about the base's z axis and a massless-enough link of length R along x,
#: the tool at its tip with the link's orientation: a door-like lever whose torque is F r.
R = 0.7
ONE_JOINT_URDF = f"""<?xml version="1.0"?>
<robot name="lever">
  <link name="mrr_base"/>
  <link name="arm">
    <inertial><origin xyz="{R / 2} 0 0"/><mass value="1.0"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>
  </link>
  <link name="tool"/>
  <joint name="waist" type="revolute">
    <parent link="mrr_base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="1" effort="100"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="arm"/><child link="tool"/><origin xyz="{R} 0 0"/>
  </joint>
</robot>
"""


def test_a_single_joint_lever_gives_peak_f_r_and_p2p_from_the_pull_range() -> None:
    model = ArmModel(ONE_JOINT_URDF, wrist_frame=None)
    # the pull grows from 10 to 40 N along the walk while the lever turns; the body pull
    # (5.1) is along the tool's y, perpendicular to the lever, so tau = J_b^T F_b = +-F r
    # whatever q is, and the joint's axis is vertical, so gravity adds nothing
    pulls = np.linspace(10.0, 40.0, 7)
    angles = np.linspace(-0.4, 0.6, 7)
    taus = []
    for q, f in zip(angles, pulls, strict=True):
        sample = model.evaluate([q])
        taus.append(sample.body_jacobian.T @ door_pull_wrench(float(f)) + sample.gravity)
    figures = torque_figures(model.joint_names, taus)
    assert figures.peak["waist"] == pytest.approx(40.0 * R, rel=1e-9)
    assert figures.p2p["waist"] == pytest.approx((40.0 - 10.0) * R, rel=1e-9)


def test_size_and_fluctuation_disagree_where_a_torque_starts_at_zero() -> None:
    # waist 0: the waist torque rises from 0 (the pull in the arm's plane) -> p-p = peak;
    # waist 30: it sits near 10 N·m and barely moves -> a small p-p, a large peak
    at_0 = [[0.0, 20.0, 9.0], [4.0, 22.0, 9.5], [6.0, 24.0, 9.0]]
    at_30 = [[10.0, 22.0, 9.0], [10.5, 23.0, 9.2], [11.0, 24.0, 9.4]]
    f0 = torque_figures(MRR_JOINTS, at_0).sums()
    f30 = torque_figures(MRR_JOINTS, at_30).sums()
    assert f0["mrr_torque_p2p_sum_nm"] == pytest.approx(6.0 + 4.0 + 0.5)
    assert f0["mrr_torque_peak_sum_nm"] == pytest.approx(6.0 + 24.0 + 9.5)
    assert f30["mrr_torque_p2p_sum_nm"] == pytest.approx(1.0 + 2.0 + 0.4)
    assert f30["mrr_torque_peak_sum_nm"] == pytest.approx(11.0 + 24.0 + 9.4)
    by_p2p = rank({0.0: f0["mrr_torque_p2p_sum_nm"], 30.0: f30["mrr_torque_p2p_sum_nm"]})
    by_peak = rank({0.0: f0["mrr_torque_peak_sum_nm"], 30.0: f30["mrr_torque_peak_sum_nm"]})
    assert ranking_text(by_p2p) == "+30 < 0"
    assert ranking_text(by_peak) == "0 < +30"


def test_peak_is_the_largest_magnitude_of_either_sign() -> None:
    figures = torque_figures(("a",), [[-5.0], [2.0], [3.0]])
    assert figures.peak == {"a": 5.0}
    assert figures.p2p == {"a": 8.0}
    assert figures.std["a"] == pytest.approx(float(np.std([-5.0, 2.0, 3.0])))


@pytest.mark.parametrize(
    "tau", [[], [[1.0, 2.0]], [[1.0], [2.0, 3.0]], [[math.nan, 1.0, 2.0]]], ids=str
)
def test_malformed_torques_are_refused_with_the_reason(tau) -> None:
    with pytest.raises(ValueError, match="tau"):
        torque_figures(MRR_JOINTS, tau)


def test_a_missing_joint_in_the_sum_is_named() -> None:
    figures = torque_figures(("waist", "shoulder"), [[1.0, 2.0]])
    with pytest.raises(KeyError, match="elbow"):
        figures.sums()
