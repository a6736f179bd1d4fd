"""The executor helper: the choice by MRR_EXECUTOR, and a spin loop that runs timers and stops."""

from __future__ import annotations

import contextlib
import threading
import time

import pytest
import rclpy
from mrr_ros_common.executors import EXECUTOR_ENV, executor_kind, make_executor, spin
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor


@pytest.mark.parametrize(
    ("value", "kind"),
    [(None, "single"), ("single", "single"), ("EVENTS", "events"), ("x", "single")],
)
def test_executor_kind_from_the_environment(monkeypatch, value, kind):
    if value is None:
        monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    else:
        monkeypatch.setenv(EXECUTOR_ENV, value)
    assert executor_kind() == kind


@pytest.mark.parametrize("kind", ["events", "single"])
def test_spin_runs_a_timer_and_returns_on_shutdown(kind):
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("executor_test", context=context)
    fired = []
    node.create_timer(0.004, lambda: fired.append(time.monotonic()))
    executor = make_executor(context, kind)
    assert isinstance(executor, SingleThreadedExecutor) == (kind == "single")
    executor.add_node(node)
    threading.Timer(0.5, lambda: rclpy.try_shutdown(context=context)).start()
    started = time.monotonic()
    with contextlib.suppress(ExternalShutdownException):
        spin(executor, context)
    elapsed = time.monotonic() - started
    executor.shutdown(timeout_sec=1.0)
    node.destroy_node()
    assert elapsed < 2.0  # it stopped on shutdown (the events executor's own spin() does not)
    assert len(fired) >= 25  # a 250 Hz timer ran (nominally 125 times in 0.5 s)


def test_quiet_shutdown_swallows_the_shutdown_race_and_nothing_else():
    from mrr_ros_common.executors import RCLError, quiet_shutdown

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        # the context is fine: a real error propagates
        with pytest.raises(RCLError), quiet_shutdown(context):
            raise RCLError("publisher's context is invalid")
        with pytest.raises(ValueError), quiet_shutdown(context):
            raise ValueError("not ours")
        with quiet_shutdown(context):
            raise KeyboardInterrupt
    finally:
        rclpy.try_shutdown(context=context)
    with quiet_shutdown(context):  # shut down under it: the race ends quietly
        raise RCLError("failed to initialize wait set: rcl_shutdown() was called")
