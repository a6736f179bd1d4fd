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
    """A run that a stall of the host ends before the fault is run again (at most 3 runs):
    on this 2-core virtual machine the hypervisor takes a CPU for 100 ms now and then, and
    the modules' watchdogs rightly stop the task; the assertions hold for the run the fault
    was injected in."""
    from mrr_bringup.fault_campaign import Fault, case_setup, run_fault_case

    fault = Fault(f"hang_{hang}", "hang", "arm_controller", hang)
    row = run_fault_case(fault, case_setup(), tmp_path, attempts=3)
    assert row["injected"], row
    assert row["task_success"] is False, row
    assert "hung or stalled" in row["task_message"], row["task_message"]
    stages = row["stages"]
    assert "pull" not in stages[stages.index("pull") + 1 :], stages
    # the sim's truth and the modules' own reports
    assert row["door_after_fault_deg"] <= 1.0, row
    assert row["largest_joint_motion_rad"] <= 0.03, row["joint_motion_rad"]
    assert row["held_after_s"] is not None and row["held_after_s"] <= 0.1, row
    assert row["peak_knob_force_n"] <= 1.5 * row["pull_before_fault_n"], row
    assert "TORQUE" not in row["final_modes"].values(), row["final_modes"]
