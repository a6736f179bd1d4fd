"""Process settings of a node with a control cycle (mrr_ros_common.control_process)."""

from __future__ import annotations

import gc
import sys

import pytest
from mrr_ros_common.control_process import (
    SWITCH_INTERVAL,
    freeze_startup,
    set_switch_interval,
    tune_control_process,
)


@pytest.fixture
def restored():
    interval = sys.getswitchinterval()
    yield
    sys.setswitchinterval(interval)
    gc.unfreeze()


def test_the_hand_over_interval_is_shortened_never_lengthened(restored) -> None:
    sys.setswitchinterval(0.005)  # CPython's default
    set_switch_interval()
    assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL)
    sys.setswitchinterval(1e-4)  # a process that asked for less keeps it
    set_switch_interval()
    assert sys.getswitchinterval() == pytest.approx(1e-4, abs=2e-6)  # held in whole us


def test_what_start_up_built_is_kept_out_of_later_collections(restored) -> None:
    gc.unfreeze()
    kept = [[i] for i in range(1000)]  # containers the collector tracks
    before = gc.get_freeze_count()
    freeze_startup()
    assert gc.get_freeze_count() >= before + len(kept)
    assert not any(obj is kept for obj in gc.get_objects())  # no later pass walks it


def test_tuning_does_both(restored) -> None:
    gc.unfreeze()
    sys.setswitchinterval(0.005)
    tune_control_process()
    assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL)
    assert gc.get_freeze_count() > 0
