"""The demo's evaluation of a run (mrr_bringup.evaluation.evaluate): steady pulling, figures."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mrr_bringup.evaluation import (
    MOVING_SPEED_DEG,
    STEADY_AFTER,
    TRANSITION_WINDOW_S,
    RunRecord,
    contact_peaks,
    evaluate,
    steady_mask,
)


def _record(along: float, internal: float, commanded: float | None) -> RunRecord:
    """A pull stage from wall time 10 s to 20 s; the door rests until 12 s, then turns at
    5 deg/s. While it rests its friction holds it and the knob sees 80 N sideways (the
    breakaway, not steady pulling); then `along` N along the pull and `internal` N sideways."""
    record = RunRecord()
    record.stage_changes = [(0.0, "approach"), (10.0, "pull"), (20.0, "reposition")]
    for wall in np.arange(9.0, 21.0, 0.01):
        moving = 12.0 <= wall < 20.0
        speed = math.radians(5.0) if moving else 0.0
        fx = internal if moving else 80.0
        fy = -along if moving else -5.0
        record.door.append((wall, 0.0, fx, fy, 0.0, speed))
    if commanded is not None:
        record.commands = [(w, commanded) for w in np.arange(9.0, 21.0, 0.008)]
    return record


def test_steady_pulling_starts_after_the_door_moves_not_at_the_stage_entry():
    wall = np.arange(9.0, 21.0, 0.01)
    speed = np.where((wall >= 12.0) & (wall < 20.0), math.radians(5.0), 0.0)
    stages = [(10.0, "pull"), (20.0, "reposition")]
    mask = steady_mask(wall, stages, wall, speed, [])
    assert wall[mask].min() == pytest.approx(12.0 + STEADY_AFTER, abs=0.025)  # 10 ms samples
    assert wall[mask].max() < 20.0
    # a pull in which the door never moves has no steady part
    still = steady_mask(wall, [(10.0, "pull")], wall, np.zeros_like(wall), [])
    assert not still.any()
    assert MOVING_SPEED_DEG < 5.0


def test_steady_pulling_starts_after_the_joints_are_in_the_pulls_modes():
    """The door still turns from the repositioning when the pull stage begins (it moves from
    9 s on): steady pulling waits for the mode switch into the pull (the last joint reports
    TORQUE at 10.6 s), not for the stage entry at 10 s."""
    wall = np.arange(9.0, 21.0, 0.01)
    speed = np.where(wall < 20.0, math.radians(5.0), 0.0)
    passive, torque = 3, 2
    modes = [
        (8.0, (passive,) * 3),  # the repositioning
        (10.2, (torque, passive, passive)),
        (10.6, (torque,) * 3),
        (20.1, (passive,) * 3),  # the next stage's switch is not this pull's
    ]
    mask = steady_mask(wall, [(10.0, "pull"), (20.0, "reposition")], wall, speed, modes)
    assert wall[mask].min() == pytest.approx(10.6 + STEADY_AFTER, abs=0.025)
    assert wall[mask].max() < 20.0
    # without any mode change inside the pull, the stage entry counts
    same = steady_mask(wall, [(10.0, "pull"), (20.0, "reposition")], wall, speed, modes[:1])
    assert wall[same].min() == pytest.approx(10.0 + STEADY_AFTER, abs=0.025)


def test_figures_are_judged_against_the_commanded_force():
    figures = evaluate(_record(along=21.0, internal=3.0, commanded=22.0), pull_force=30.0)
    assert figures["mean_commanded_force_n"] == pytest.approx(22.0)
    assert figures["mean_knob_force_along_pull_n"] == pytest.approx(21.0)
    assert figures["along_pull_error_pct"] == pytest.approx(100.0 * (21.0 - 22.0) / 22.0)
    # the 80 N of the breakaway are not in it
    assert figures["peak_internal_force_n"] == pytest.approx(3.0)
    assert figures["internal_force_p95_n"] == pytest.approx(3.0)
    assert figures["internal_force_pct"] == pytest.approx(100.0 * 3.0 / 22.0)


def test_a_run_that_commands_no_force_has_no_verdict_against_it():
    figures = evaluate(_record(along=25.0, internal=4.0, commanded=None), pull_force=30.0)
    assert math.isnan(figures["mean_commanded_force_n"])
    assert "along_pull_error_pct" not in figures
    assert figures["mean_knob_force_along_pull_n"] == pytest.approx(25.0)


def test_the_commanded_pull_and_the_joint_torques_are_read_from_the_bag(tmp_path) -> None:
    from geometry_msgs.msg import WrenchStamped
    from mrr_bringup.evaluation import read_bag_series
    from mrr_bringup.recorder import BagWriter
    from mrr_bringup.rosbag2_schema import QosProfile
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    arm = ["waist", "shoulder", "elbow", "wrist_yaw", "wrist_pitch", "gripper_roll"]
    t0 = 1_800_000_000_000_000_000  # log times: system clock, ns
    with BagWriter(tmp_path / "run") as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState", [QosProfile()])
        w.add_topic(
            "/mrr/supervisor/wrench_command", "geometry_msgs/msg/WrenchStamped", [QosProfile()]
        )
        for i in range(10):
            # the supervisor's stamps are sim time: 100 s + 4 ms per cycle; the log times
            # (when the recorder got them) run on another clock, and late
            sim_ns = 100_000_000_000 + i * 4_000_000
            names = arm if i else arm[:2]  # the first names only the states already in
            js = JointState(name=names, effort=[float(i + k) for k in range(len(names))])
            js.header.stamp.sec, js.header.stamp.nanosec = divmod(sim_ns, 1_000_000_000)
            w.write("/joint_states", serialize_message(js), t0 + i * 9_000_000)
            c = WrenchStamped()
            c.header.stamp = js.header.stamp
            c.wrench.force.y = -2.0 * i  # the pull is along -y of tool
            w.write("/mrr/supervisor/wrench_command", serialize_message(c), t0 + i * 9_000_000)
    commands, efforts, names = read_bag_series(tmp_path / "run")
    assert names == arm
    assert len(efforts) == 9  # the partial first state is left out
    assert efforts[0][0] == pytest.approx(100.004, abs=1e-9)
    assert efforts[0][1] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert len(commands) == 10
    assert commands[3] == pytest.approx((100.012, 6.0), abs=1e-9)
    assert read_bag_series(tmp_path / "no_bag") == ([], [], [])


def test_sensor_to_actuation_figures_come_from_the_sims_last_histogram():
    from mrr_bringup.evaluation import read_sensor_to_actuation, sensor_to_actuation_from_values
    from mrr_sim.module_firmware import format_histogram

    def values(counts):
        return {
            "sensor_to_actuation_histogram": format_histogram(counts),
            "sensor_to_actuation_bin_ms": "0.1",
        }

    # 985 ages in [4.0, 4.1) ms, 10 in [8.0, 8.1), 5 in [30.0, 30.1); the last message counts
    run = [values({40: 10}), {"sim_time": "1.0"}, values({40: 985, 80: 10, 300: 5})]
    figures, note = sensor_to_actuation_from_values(run)
    assert note == ""
    assert figures["sensor_to_actuation_p50_ms"] == pytest.approx(4.1)
    assert figures["sensor_to_actuation_p99_ms"] == pytest.approx(8.1)
    assert figures["sensor_to_actuation_max_ms"] == pytest.approx(30.1)
    assert figures["sensor_to_actuation_samples"] == 1000
    # nothing measured: null, and why
    figures, note = sensor_to_actuation_from_values([{"sim_time": "1.0"}])
    assert figures["sensor_to_actuation_p50_ms"] is None and "no sensor_to_actuation" in note
    figures, note = sensor_to_actuation_from_values([values({})])
    assert figures["sensor_to_actuation_max_ms"] is None and "no COMMAND" in note
    figures, note = read_sensor_to_actuation(Path("/nonexistent/bag"))
    assert figures["sensor_to_actuation_p99_ms"] is None and note


def test_the_summary_peak_is_the_largest_knob_force_peak_of_the_run(tmp_path) -> None:
    from types import SimpleNamespace

    from mrr_bringup.demo import RunSpec
    from mrr_bringup.evaluation import run_entry

    result = SimpleNamespace(
        success=True,
        duration=1.0,
        control_rate_hz=250.0,
        late_cycles=0,
        cycles=250,
        latency_p50_ms=0.5,
        latency_p99_ms=1.0,
        angle_reached=0.5,
        message="",
        failed_module="",
    )
    record = _record(20.0, 1.0, 21.0)
    record.knob_force_peaks = [(9.0, 3.0), (12.0, 97.5), (15.0, 21.0)]
    run = RunSpec("peak", "force")
    args = dict(result=result, angle=0.5, bag_dir=tmp_path, started=0.0, codes={})
    assert run_entry(run, record, **args)["peak_knob_force_n"] == 97.5
    record.knob_force_peaks = []  # no sample came (a sim without the field): no figure
    assert run_entry(run, record, **args)["peak_knob_force_n"] is None


def test_the_grasp_and_transition_peaks_come_from_their_windows():
    """Grasp: from the grasp stage to the first pull; transitions: TRANSITION_WINDOW_S after
    each pull onset, repositioning and release. The steady pull between them counts in neither."""
    stages = [(0.0, "approach"), (5.0, "grasp"), (6.0, "pull"), (12.0, "reposition"),
              (14.0, "pull"), (20.0, "release"), (20.2, "done")]  # fmt: skip
    peaks = [(t / 100.0, 10.0) for t in range(0, 2100)]  # 10 N everywhere, 100 Hz
    marks = {4.9: 99.0, 5.5: 12.0, 6.1: 30.0, 9.0: 80.0, 12.2: 25.0, 14.0 + TRANSITION_WINDOW_S
             + 0.1: 70.0, 20.1: 28.0}  # fmt: skip
    peaks = [(t, marks.get(round(t, 2), f)) for t, f in peaks]
    figures = contact_peaks(peaks, stages)
    # 99 N is in the approach (not grasped yet), 80 N and 70 N in steady pulling
    assert figures == {"grasp_peak_force_n": 12.0, "transition_peak_force_n": 30.0}
    assert contact_peaks(peaks, [(0.0, "approach")]) == {
        "grasp_peak_force_n": None,
        "transition_peak_force_n": None,
    }


def test_the_angle_reached_is_the_doors_at_the_release_not_after_its_closer_shut_it():
    """Seed 1's door 29 (a 24 N·m/rad closer against 6.4 N·m of friction): the task reached
    30 deg and released; the door swung back to 18.5 deg by the end of the run. The angle
    reached is the one at the stage change to release; without a release, there is none."""
    from mrr_bringup.evaluation import release_angle

    record = RunRecord()
    record.stage_changes = [(0.0, "approach"), (5.0, "pull"), (20.0, "release"), (21.0, "done")]
    record.door = [(t, math.radians(min(30.0, 2.0 * max(0.0, t - 5.0)) if t <= 20.0
                                   else 30.0 - 11.5 * (t - 20.0)), 0.0, 0.0, 0.0, 0.0)
                   for t in np.arange(0.0, 21.01, 0.01)]  # fmt: skip
    assert math.degrees(record.door[-1][1]) == pytest.approx(18.5, abs=0.2)
    assert math.degrees(release_angle(record)) == pytest.approx(30.0, abs=1e-6)
    aborted = RunRecord(door=record.door[:900], stage_changes=[(5.0, "pull"), (9.0, "aborted")])
    assert release_angle(aborted) is None
