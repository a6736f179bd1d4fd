"""The arm controller's same-process ports, hand-off and loop figures (no graph)."""

from __future__ import annotations

import threading

import pytest
from mrr_arm_controller.arm_controller import without_sim_time
from mrr_arm_controller.in_process import InProcessClient, InProcessCommand
from mrr_arm_controller.loop_stats import LoopStats, SectionStats
from mrr_ros_common.handoff import DeferredPublisher, HandOff
from std_srvs.srv import SetBool


def test_a_command_port_delivers_the_values_on_the_calling_thread():
    got = []
    port = InProcessCommand(lambda s, f: got.append((s, f, threading.get_ident())))
    port.publish_values(0.25, -1.5)
    assert got == [(0.25, -1.5, threading.get_ident())]


def test_a_client_answers_within_the_call_for_plain_and_coroutine_handlers():
    def plain(request, response):
        response.success = request.data
        response.message = "plain"
        return response

    async def coroutine(request, response):
        response.success = not request.data
        response.message = "coroutine"
        return response

    request = SetBool.Request(data=True)
    for handler, success in ((plain, True), (coroutine, False)):
        future = InProcessClient(SetBool, handler, "/x/set").call_async(request)
        assert future.done()
        assert future.result().success is success
    assert InProcessClient(SetBool, plain, "/x/set").service_is_ready()


def test_a_coroutine_that_would_wait_fails_instead_of_blocking():
    from rclpy.task import Future

    never = Future()

    async def waits(request, response):
        await never
        return response

    future = InProcessClient(SetBool, waits, "/x/set").call_async(SetBool.Request())
    assert future.done()
    with pytest.raises(RuntimeError, match="not in this process"):
        future.result()


def test_a_handler_error_reaches_the_caller_through_the_future():
    def broken(request, response):
        raise ValueError("bad request")

    future = InProcessClient(SetBool, broken, "/x/set").call_async(SetBool.Request())
    with pytest.raises(ValueError, match="bad request"):
        future.result()


def test_the_hand_off_runs_posts_in_order_drops_beyond_capacity_and_survives_errors():
    errors = []
    handoff = HandOff(capacity=3, on_error=errors.append)
    ran = []
    handoff.post(lambda: ran.append(1))
    handoff.post(lambda: 1 / 0)
    handoff.post(lambda: ran.append(3))
    handoff.post(lambda: ran.append(4))  # beyond capacity: dropped, counted
    assert handoff.dropped == 1
    assert handoff.run_pending() == 3
    assert ran == [1, 3]
    assert len(errors) == 1 and isinstance(errors[0], ZeroDivisionError)


def test_the_hand_off_thread_publishes_what_a_deferred_publisher_got():
    class Recorder:
        topic_name = "/t"

        def __init__(self):
            self.got = []
            self.done = threading.Event()

        def publish(self, msg):
            self.got.append((msg, threading.get_ident()))
            self.done.set()

    handoff = HandOff()
    handoff.start()
    try:
        target = Recorder()
        DeferredPublisher(target, handoff).publish("m")
        handoff.flush()
        assert target.done.wait(2.0)
        assert target.got[0][0] == "m"
        assert target.got[0][1] != threading.get_ident()
    finally:
        handoff.stop()


def test_loop_stats_count_late_starts_and_compute_percentiles():
    stats = LoopStats(0.004)
    t = 0.0
    for k in range(100):
        t += 0.004 if k != 50 else 0.010  # one start 2.5 periods after the previous
        stats.record(t, t + (0.001 if k < 99 else 0.003))
    figures = stats.figures()
    assert figures.cycles == 100
    assert figures.late_cycles == 1
    assert figures.compute_p50_ms == pytest.approx(1.0)
    assert figures.compute_max_ms == pytest.approx(3.0)
    assert figures.rate_hz == pytest.approx(99 / (t - 0.004), rel=1e-6)
    sections = SectionStats(("read", "update"))
    sections.record(0.001, 0.002)
    assert sections.as_dict() == {
        "read_p50_ms": 1.0,
        "read_p99_ms": 1.0,
        "update_p50_ms": 2.0,
        "update_p99_ms": 2.0,
    }


def test_hosted_nodes_get_no_use_sim_time_rule():
    args = ["--ros-args", "-p", "use_sim_time:=true", "-p", "torque_loop:=true"]
    assert without_sim_time(args) == ["--ros-args", "-p", "torque_loop:=true"]
    assert without_sim_time(["--ros-args", "-p", "x:use_sim_time:=true"]) == []
    assert without_sim_time(["--ros-args", "--params-file", "f.yaml"]) == [
        "--ros-args",
        "--params-file",
        "f.yaml",
    ]
