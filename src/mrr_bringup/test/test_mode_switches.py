"""Mode-switch spreads from state samples (mrr_bringup.mode_switches), no bag needed."""

from __future__ import annotations

import pytest
from mrr_bringup.mode_switches import group_switches, transitions


def test_a_group_switch_spread_is_first_to_last_module_and_single_changes_are_no_switch():
    samples = []
    for k in range(10):  # three modules at 250 Hz, switching 1 -> 2 at cycles 3, 3 and 5
        t = k * 0.004
        samples += [(t, "a", 1 if k < 3 else 2), (t, "b", 1 if k < 3 else 2)]
        samples.append((t, "c", 1 if k < 5 else 2))
    samples.append((1.0, "a", 3))  # a lone module changing later: not a group switch
    (switch,) = group_switches(transitions(samples))
    assert switch.modules == ("a", "b", "c")
    assert switch.start == pytest.approx(0.012)
    assert switch.spread == pytest.approx(0.008)


def test_switches_farther_apart_than_the_window_are_separate():
    samples = [(0.0, m, 1) for m in "ab"]
    samples += [(0.1, m, 2) for m in "ab"] + [(0.3, m, 3) for m in "ab"]
    switches = group_switches(transitions(samples), window=0.05)
    assert [s.start for s in switches] == [0.1, 0.3]
    assert all(s.spread == 0.0 for s in switches)


def test_a_fault_cascade_is_no_commanded_switch():
    samples = [(0.0, m, 2) for m in "abc"]
    samples += [(0.5, "a", 5), (0.508, "b", 5), (0.508, "c", 5)]  # FAULT, one by one
    assert group_switches(transitions(samples)) == []
    assert len(group_switches(transitions(samples, ignore=frozenset()))) == 1
