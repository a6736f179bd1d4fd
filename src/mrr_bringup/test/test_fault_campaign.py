"""The fault campaign's figures and cases (mrr_bringup.fault_campaign), without a graph.

The campaign itself runs the whole graph once per fault (``./mrr experiment faults``); a hang
case runs in CI as ``test/test_task_faults.py``. Here: which faults a graph gets, and that each
figure of a row is what the records say.
"""

from __future__ import annotations

import random
from pathlib import Path

import pytest
from mrr_bringup.bringup import ProcessSpec
from mrr_bringup.evaluation import RunRecord
from mrr_bringup.fault_campaign import (
    CampaignError,
    Fault,
    FaultInjector,
    ModuleReport,
    campaign_faults,
    case_row,
    cut_time,
    garbage_frame,
    held_after,
    markdown_table,
    motion_after,
    pull_before,
    select_faults,
    write_tables,
)

MODULES = {"waist": 1, "shoulder": 2}


def _spec(name: str, package: str, executable: str) -> ProcessSpec:
    return ProcessSpec(name=name, package=package, executable=executable)


def test_every_process_that_commands_modules_gets_a_kill_and_two_hangs() -> None:
    new = [
        _spec("sim", "mrr_sim", "sim"),
        _spec("arm_controller", "mrr_arm_controller", "arm_controller"),
        _spec("recorder", "mrr_bringup", "recorder"),
    ]
    names = [f.name for f in campaign_faults(new)]
    assert names == [
        "kill_arm_controller",
        "hang_300ms_arm_controller",
        "hang_3s_arm_controller",
        "lost_shoulder",
        "bus_garbage",
    ]
    old = [
        _spec("sim", "mrr_sim", "sim"),
        _spec("drivers", "mrr_joint_driver", "joint_driver_container"),
        _spec("wrist", "mrr_wrist", "wrist"),
        _spec("supervisor", "mrr_supervisor", "supervisor"),
    ]
    faults = campaign_faults(old, module="elbow")
    assert [f.target for f in faults if f.kind == "kill"] == ["drivers", "wrist", "supervisor"]
    assert [f.duration for f in faults if f.kind == "hang"] == [0.3, 3.0] * 3
    assert faults[-2] == Fault("lost_elbow", "module_lost", "elbow")
    assert [f.name for f in select_faults(faults, ["bus_garbage", "kill_wrist"])] == [
        "kill_wrist",
        "bus_garbage",
    ]
    with pytest.raises(CampaignError, match="no fault kill_nobody"):
        select_faults(faults, ["kill_nobody"])
    with pytest.raises(CampaignError, match="no module nose to lose"):
        FaultInjector(Fault("lost_nose", "module_lost", "nose"), "239.74.163.2", 1, MODULES)


def test_garbage_is_seeded_and_half_of_it_on_the_module_ids() -> None:
    from mrr_protocol import codec

    first = [garbage_frame(random.Random(5), [1, 2]) for _ in range(3)]
    assert first == [garbage_frame(random.Random(5), [1, 2]) for _ in range(3)]
    rng = random.Random(7)
    frames = [garbage_frame(rng, [1, 2]) for _ in range(4000)]
    own = {codec.arbitration_id(f, n) for f in codec.Frame for n in (1, 2)}
    on_ids = sum(1 for arbitration, _ in frames if arbitration in own)
    assert 0.45 < on_ids / len(frames) < 0.6
    assert all(0 <= a <= 0x7FF and len(d) <= 8 for a, d in frames)


def test_motion_is_measured_from_the_last_sample_before_the_fault() -> None:
    samples = [(0.0, 1.0), (0.9, 2.0), (1.1, 2.5), (1.2, 1.4), (2.0, 2.1)]
    assert motion_after(samples, 1.0) == pytest.approx(0.6)  # from 2.0: up 0.5, down 0.6
    assert motion_after(samples, -1.0) == pytest.approx(1.5)  # from the first sample
    assert motion_after(samples, 3.0) is None


def test_the_pull_before_the_fault_is_the_mean_knob_force_over_half_a_second() -> None:
    door = [(t / 100, 0.1, 3.0, 4.0, 0.0, 0.0) for t in range(100)]  # |F| = 5 N
    door += [(1.0 + t / 100, 0.1, 30.0, 40.0, 0.0, 0.0) for t in range(100)]  # then 50 N
    assert pull_before(door, 0.95) == pytest.approx(5.0)
    assert pull_before(door, 5.0) is None


def test_held_is_when_the_last_module_stopped_being_driven_for_good() -> None:
    torque, position, fault = 2, 1, 5
    reports = {
        1: ModuleReport([(9.0, torque, 0), (10.05, fault, 1)]),
        2: ModuleReport(
            [(9.0, torque, 0), (10.02, fault, 1), (10.03, torque, 0), (10.08, position, 0)]
        ),
    }
    assert held_after(reports, 10.0, [1, 2]) == pytest.approx(0.08)
    assert held_after(reports, 10.0, [1]) == pytest.approx(0.05)
    reports[1].add(10.5, torque, 0)  # driven again at the end: not held
    assert held_after(reports, 10.0, [1, 2]) is None
    assert reports[2].mode_at(10.025) == fault and reports[2].mode_at(8.0) is None


def test_a_row_is_judged_by_the_issue_limits(tmp_path: Path) -> None:
    fault = Fault("kill_arm_controller", "kill", "arm_controller")
    injector = FaultInjector(fault, "239.74.163.2", 1, MODULES)
    injector.injected_at, injector.fault_sim_time, injector.injected_at_deg = 100.0, 20.0, 5.2
    injector.stages = ["approach", "grasp", "pull"]
    injector.reports = {
        1: ModuleReport([(99.0, 2, 0), (100.055, 5, 1)]),
        2: ModuleReport([(99.0, 2, 0), (100.052, 5, 1)]),
    }
    record = RunRecord(
        door=[(19.5 + i * 0.01, 0.09 + i * 1e-4, 20.0, 0.0, 0.0, 0.0) for i in range(100)],
        knob_force_peaks=[(19.9, 80.0), (20.1, 25.0), (21.0, 29.0)],
        joint_truth=[(19.99, (0.5, -0.2)), (20.5, (0.51, -0.2)), (21.0, (0.52, -0.19))],
        joint_truth_names=["waist", "shoulder"],
    )
    entry = {"success": False, "message": "no result: the open_door server went away"}
    row = case_row(fault, injector, entry, record)
    assert row["held_after_s"] == pytest.approx(0.055)
    assert row["joint_motion_rad"] == {
        "waist": pytest.approx(0.02),
        "shoulder": pytest.approx(0.01),
    }
    assert row["peak_knob_force_n"] == 29.0  # the 80 N before the fault does not count
    assert row["pull_before_fault_n"] == pytest.approx(20.0)
    assert row["final_modes"] == {"waist": "FAULT", "shoulder": "FAULT"}
    assert row["checks"] == {
        "door": True,
        "joints": True,
        "knob_force": True,
        "held": True,
        "task_stopped_with_cause": True,
    }
    assert row["pass"] and row["verdict"] == "ok"
    # a slower hold and a joint that ran on fail, and say which check failed
    injector.reports[2].add(100.3, 1, 0)
    injector.reports[2].changes[1] = (100.2, 5, 1)
    record.joint_truth.append((21.5, (0.6, -0.19)))
    late = case_row(fault, injector, entry, record)
    assert not late["pass"] and late["verdict"] == "joints; held"
    table = markdown_table([row, late])
    assert row["door_after_fault_deg"] == pytest.approx(0.29, abs=0.01)  # 0.005 rad
    assert f"| kill -9 of arm_controller | {row['door_after_fault_deg']} deg |" in table
    assert "55 ms" in table and "2 FAULT" in table and "no: joints; held" in table
    written = write_tables([row], tmp_path, tmp_path / "copy.json")
    assert written.read_text() == markdown_table([row])
    assert (tmp_path / "copy.json").read_text() == (tmp_path / "faults.json").read_text()


def test_runs_lost_before_the_fault_are_listed_with_the_host_steal() -> None:
    from mrr_bringup.fault_campaign import host_steal

    steal = host_steal()
    assert steal is None or steal >= 0.0
    row = {
        "description": "kill -9 of arm_controller",
        "pass": True,
        "earlier_attempts": [{"task_message": "supervisor cycle 107 ms late", "host_steal_s": 0.4}],
    }
    table = markdown_table([row])
    assert table.splitlines()[2].endswith("| yes | 2 |")
    assert "- kill -9 of arm_controller: supervisor cycle 107 ms late (host steal 0.4 s)" in table


def test_a_fault_that_never_came_is_no_pass() -> None:
    fault = Fault("bus_garbage", "garbage", duration=2.0)
    injector = FaultInjector(fault, "239.74.163.2", 1, MODULES)
    row = case_row(fault, injector, {"success": False, "message": "aborted"}, RunRecord())
    assert not row["pass"] and row["verdict"].startswith("not injected")


def test_a_cut_cable_is_dated_by_the_modules_last_state_not_by_the_request():
    """The sim applies the cut some time after the parameter request (its answer came 110 ms
    late in one run); the module's last STATE seen on the bus, read after the answer, dates
    it. None since the request says nothing of the cut: the request's time stands."""
    assert cut_time(10.104, requested_at=10.0) == 10.104
    assert cut_time(10.2, requested_at=10.0) == 10.2  # the sim's answer was late
    assert cut_time(9.99, requested_at=10.0) == 10.0  # from before the request
    assert cut_time(None, requested_at=10.0) == 10.0
