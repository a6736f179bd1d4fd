"""mrr report: every plot from a bag that has the topics; honest skips when it has not."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from geometry_msgs.msg import WrenchStamped
from mrr_bringup.recorder import BagWriter
from mrr_bringup.report import (
    build_report,
    fit_circle,
    gravity_thesis,
    load,
    wrist_centre_thesis,
)
from mrr_bringup.rosbag2_schema import QosProfile
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from mrr_msgs.msg import DoorState, ModuleState

JOINTS = ["waist", "shoulder", "elbow"]


def _door_bag(bag: Path, with_door: bool = True, partial_start: bool = False) -> None:
    """A 4 s door opening: waist sweeps, shoulder/elbow passive; 50 Hz.

    ``partial_start``: the first /joint_states name only two joints, as the supervisor's do
    before every module's state has come in.
    """
    t0 = 1_800_000_000_000_000_000
    with BagWriter(bag) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState", [QosProfile()])
        for j in JOINTS:
            w.add_topic(f"/mrr/{j}/state", "mrr_msgs/msg/ModuleState", [QosProfile()])
        if with_door:
            w.add_topic("/sim/door", "mrr_msgs/msg/DoorState", [QosProfile()])
            w.add_topic(
                "/mrr/supervisor/wrench_command", "geometry_msgs/msg/WrenchStamped", [QosProfile()]
            )
            w.add_topic("/mrr/supervisor/door_estimate", "mrr_msgs/msg/DoorState", [QosProfile()])
        for i in range(200):
            t = i / 50
            stamp = t0 + int(t * 1e9)
            q = [0.3 * t / 4, math.radians(63) - 0.1 * t / 4, math.radians(-45) + 0.2 * t / 4]
            if partial_start and i < 5:
                js = JointState(name=JOINTS[:2], position=q[:2])
            else:
                js = JointState(name=JOINTS, position=q)
            w.write("/joint_states", serialize_message(js), stamp)
            for k, j in enumerate(JOINTS):
                mode = ModuleState.MODE_POSITION if (k == 0 or t < 1) else ModuleState.MODE_PASSIVE
                s = ModuleState(module=j, mode=mode, position=q[k], torque=5.0 * k + t)
                w.write(f"/mrr/{j}/state", serialize_message(s), stamp + 1000)
            if with_door:
                d = DoorState(angle=math.radians(14) * t / 4)
                d.knob_wrench.force.y = 24.0 + 0.5 * math.sin(t)
                w.write("/sim/door", serialize_message(d), stamp + 2000)
                c = WrenchStamped()
                c.wrench.force.y = 25.0
                w.write("/mrr/supervisor/wrench_command", serialize_message(c), stamp + 3000)
                if i % 5 == 0:  # the supervisor's estimate, at its feedback rate, 0.5 deg over
                    e = DoorState(angle=d.angle + math.radians(0.5))
                    w.write("/mrr/supervisor/door_estimate", serialize_message(e), stamp + 4000)


def test_every_plot_is_made_from_a_full_bag(tmp_path: Path, capsys) -> None:
    _door_bag(tmp_path / "run")
    plots = build_report(tmp_path / "run", tmp_path / "out")
    assert [p.skipped for p in plots] == [""] * 6
    for p in plots:
        assert p.path is not None and p.path.stat().st_size > 5000, p.name
        assert p.path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    index = (tmp_path / "out" / "index.html").read_text()
    assert all(p.path.name in index for p in plots)
    assert "eq. (3-39)" in index  # no URDF in this bag: the thesis forms, and it says so
    assert "reading bag" in capsys.readouterr().err  # the progress bar


def test_the_supervisors_estimate_is_read_beside_the_true_angle(tmp_path: Path) -> None:
    _door_bag(tmp_path / "run")
    data = load(tmp_path / "run", progress=False)
    t, true = data.door_angle.arrays()
    te, estimate = data.door_estimate.arrays()
    assert len(te) == 40 and len(t) == 200
    np.testing.assert_allclose(estimate - np.interp(te, t, true), math.radians(0.5), atol=1e-3)


def test_a_partial_first_joint_state_does_not_decide_the_layout(tmp_path: Path) -> None:
    _door_bag(tmp_path / "partial", partial_start=True)
    plots = build_report(tmp_path / "partial", tmp_path / "out", False)
    assert [p.skipped for p in plots] == [""] * 6


def test_missing_topics_are_skipped_with_the_reason(tmp_path: Path) -> None:
    _door_bag(tmp_path / "nodoor", with_door=False)
    plots = {p.name: p for p in build_report(tmp_path / "nodoor", tmp_path / "o", False)}
    assert plots["door_angle"].skipped == "no /sim/door in the bag"
    assert "wrench_command" in plots["pull_force"].skipped
    assert plots["joint_angles_vs_door"].path is None
    assert plots["mode_timeline"].path is not None and plots["wrist_centre_path"].path is not None
    md = (tmp_path / "o" / "report.md").read_text()
    assert "Skipped: no /sim/door in the bag." in md


def test_thesis_wrist_centre_and_gravity() -> None:
    # reference pose: arm stretched along +y at shoulder height, eq. (3-39) at θ = 0
    assert np.allclose(wrist_centre_thesis(np.zeros((1, 3))), [[0, 0.76, 0.62]])
    # waist +90 deg turns the reach to -x
    assert np.allclose(wrist_centre_thesis(np.array([[math.pi / 2, 0, 0]])), [[-0.76, 0, 0.62]])
    # arm pointing straight down: no gravity moment about shoulder or elbow
    assert np.allclose(gravity_thesis(np.array([[0, math.pi / 2, 0]])), 0, atol=1e-9)
    # horizontal arm: eq. (5.8)/(5.9) with Ge2 = G4 + 0.75 G3 (C23/C2 = 1)
    g = 9.80665
    ge1, ge2 = 0.5 * 0.5 * g + 1.5 * g, 1.2 * g + 1.3 * g * 1.5 / 2
    assert np.allclose(gravity_thesis(np.zeros((1, 3))), [[-0.38 * (ge1 + ge2), -0.38 * ge2]])


def test_circle_fit_recovers_a_door_arc() -> None:
    rng = np.random.default_rng(2)
    a = np.linspace(0.1, 0.5, 50)
    pts = np.column_stack([0.4 + 0.8 * np.cos(a), -0.2 + 0.8 * np.sin(a)])
    cx, cy, r = fit_circle(pts + rng.normal(0, 1e-4, pts.shape))
    assert abs(cx - 0.4) < 5e-3 and abs(cy + 0.2) < 5e-3 and abs(r - 0.8) < 5e-3
