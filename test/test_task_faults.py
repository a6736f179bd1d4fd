"""Task-level safety with real processes (issue 22): the arm controller hangs mid-pull.

The demo's graph (the sim, the arm controller, the recorder) runs one force goal, as one case of
the fault campaign (``./mrr experiment faults``, :mod:`mrr_bringup.fault_campaign`). Once the
door is pulled past 5 deg, the controller process is stopped (SIGSTOP) for 300 ms or for 3 s,
then let go on (SIGCONT). The sim is the stand-in hardware: it keeps running, so its truth says
what the door and the joints did, and the modules' own STATUS frames on the bus say when each
stopped being driven.

- the modules' watchdogs (50 ms) take over during the hang: every module is held within 100 ms,
  and the door and the joints stay put (the wrist's two motors included: nothing resumes from a
  setpoint held before the hang);
- on resuming, the supervisor's first cycle sees that it ran late beyond ``max_cycle_gap``: it
  stops pulling before it acts on anything, holds, and aborts the goal naming the cause;
- the task does not carry on after the process resumes.
"""

from __future__ import annotations

from pathlib import Path

import pytest

pytestmark = pytest.mark.graph


@pytest.mark.parametrize("hang", [0.3, 3.0], ids=["300ms", "3s"])
def test_a_hang_of_the_controller_mid_pull_stops_the_task_and_names_the_cause(
    tmp_path: Path, hang: float
) -> None:
    import mrr_description
    from mrr_bringup.demo import RunSpec, _can_port, default_graph, run_case_record
    from mrr_bringup.fault_campaign import Fault, FaultInjector, case_row

    fault = Fault(f"hang_{hang}", "hang", "arm_controller", hang)
    modules = {m.name: m.node_id for m in mrr_description.get_assembly("thesis_arm").can_modules}
    injector = FaultInjector(fault, "239.74.163.2", _can_port(0), modules, after_deg=5.0)
    entry, record = run_case_record(
        RunSpec(fault.name, "force"),
        tmp_path,
        default_graph(),
        fault=injector,
        follow_joint_truth=True,
        result_timeout=120.0,
    )
    row = case_row(fault, injector, entry, record)
    assert row["injected"], injector.stages
    assert entry["success"] is False, entry
    assert "hung or stalled" in entry["message"], entry["message"]
    assert "pull" not in injector.stages[injector.stages.index("pull") + 1 :], injector.stages
    # the sim's truth and the modules' own reports
    assert row["door_after_fault_deg"] <= 1.0, row
    assert row["largest_joint_motion_rad"] <= 0.03, row["joint_motion_rad"]
    assert row["held_after_s"] is not None and row["held_after_s"] <= 0.1, row
    assert row["peak_knob_force_n"] <= 1.5 * row["pull_before_fault_n"], row
    assert "TORQUE" not in row["final_modes"].values(), row["final_modes"]
