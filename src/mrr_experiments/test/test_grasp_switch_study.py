"""The offline study of the knob force (:mod:`mrr_experiments.grasp_switch_study`, issue 23):
the door's breakaway through compliant fingers against the old rigid grasp, sim and firmware
only."""

from __future__ import annotations

from mrr_experiments import grasp_switch_study as study


def test_the_breakaway_reaches_the_knob_through_the_fingers_not_as_a_spike():
    """With the rigid grasp the loop from the stuck drives through the stuck hinge is
    statically indeterminate and the breakaway handed the knob about 60 N in one physics step;
    through the compliant fingers the knob force stays at the pull (issue 23: at most 1.5 times
    the largest commanded pull). Both open the door."""
    ceiling = 1.5 * study.PULL_MAX
    soft = study.run(grasp="soft", approach="compliant")
    rigid = study.run(grasp="rigid", approach="compliant")
    assert soft["pull_door_deg"] > 1.0 and rigid["pull_door_deg"] > 1.0  # both broke away
    assert soft["pull_peak_n"] <= ceiling, soft
    assert soft["grasp_peak_n"] < 15.0, soft
    assert rigid["pull_peak_n"] > ceiling, rigid  # the mechanism the fingers remove
