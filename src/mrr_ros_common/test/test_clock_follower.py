"""ClockFollower: /clock and a node's cycle on a thread of their own, in one process."""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable, Iterator

import pytest
import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from mrr_ros_common.clock_follower import CLOCK_QOS, ClockFollower, clock_followed
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

PERIOD = 0.004  # s


@pytest.fixture
def context() -> Iterator[rclpy.context.Context]:
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


def _node(context, name: str, sim_time: bool) -> Node:
    return Node(
        name,
        context=context,
        parameter_overrides=[Parameter("use_sim_time", value=sim_time)],
    )


def _wait(predicate: Callable[[], bool], timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


class ClockSource:
    """Publishes /clock from a node of its own (the sim's role)."""

    def __init__(self, context) -> None:
        self.node = Node("clock_source", context=context)
        self.pub = self.node.create_publisher(Clock, "/clock", CLOCK_QOS)

    def wait_for(self, subscribers: int) -> None:
        assert _wait(lambda: self.pub.get_subscription_count() >= subscribers)

    def publish_ns(self, ns: int) -> None:
        self.pub.publish(Clock(clock=TimeMsg(sec=ns // 10**9, nanosec=ns % 10**9)))

    def close(self) -> None:
        self.node.destroy_node()


def _clock_subscriptions(node: Node) -> int:
    return sum(1 for s in node.subscriptions if s.topic_name == "/clock")


def test_a_followed_node_keeps_sim_time_without_a_clock_subscription_of_its_own(context):
    nodes = [_node(context, f"followed_{i}", True) for i in range(3)]
    assert all(_clock_subscriptions(n) == 1 for n in nodes)  # rclpy's own TimeSource
    source = ClockSource(context)
    follower = ClockFollower(nodes)
    try:
        assert follower.on_sim_time and follower.moved == 3
        assert all(_clock_subscriptions(n) == 0 for n in nodes)
        follower.start()
        source.wait_for(1)  # the helper's one subscription, for all three
        assert source.pub.get_subscription_count() == 1
        stamp = 12_345_000_000
        assert _wait(
            lambda: (
                source.publish_ns(stamp)
                or all(n.get_clock().now().nanoseconds == stamp for n in nodes)
            )
        )
        assert all(n.get_parameter("use_sim_time").value for n in nodes)
    finally:
        follower.stop()
        source.close()
        for n in nodes:
            n.destroy_node()


def test_the_cycle_runs_once_per_period_of_sim_time(context):
    node = _node(context, "cycled", True)
    source = ClockSource(context)
    seen: list[int] = []
    follower = ClockFollower([node])
    follower.set_cycle(PERIOD, lambda: seen.append(node.get_clock().now().nanoseconds))
    try:
        follower.start()
        source.wait_for(1)
        start = 1_000_000_000
        step = 1_000_000  # 1 ms of sim time per message, as the sim's 1 kHz steps
        for k in range(80):
            source.publish_ns(start + k * step)
            time.sleep(0.003)  # slower than real time: the follower sees every message
        assert _wait(lambda: len(seen) >= 15)
    finally:
        follower.stop()
        source.close()
        node.destroy_node()
    gaps = [b - a for a, b in itertools.pairwise(seen)]
    # 80 ms of sim time at 4 ms: 20 cycles, one per 4 ms (a lost message delays one cycle)
    assert 15 <= len(seen) <= 21
    assert all(g >= 4 * step for g in gaps), gaps
    assert sum(g == 4 * step for g in gaps) >= len(gaps) - 3, gaps


def test_without_sim_time_the_cycle_runs_on_the_wall_clock(context):
    node = _node(context, "wall", False)
    calls: list[float] = []
    follower = ClockFollower([node])
    assert not follower.on_sim_time and follower.node is None
    follower.set_cycle(0.01, lambda: calls.append(time.monotonic()))
    follower.start()
    time.sleep(0.3)
    follower.stop()
    node.destroy_node()
    assert 15 <= len(calls) <= 35  # 30 nominal, on a loaded 2-core host


def test_without_sim_time_and_without_a_cycle_nothing_is_started(context):
    node = _node(context, "idle", False)
    follower = ClockFollower([node])
    follower.start()
    assert follower.node is None and follower._thread is None
    follower.stop()
    assert _clock_subscriptions(node) == 0
    node.destroy_node()


class _Owner:
    def __init__(self, callback: Callable[[], None]) -> None:
        self.callback = callback

    def run_cycle_on(self, follower: ClockFollower) -> None:
        follower.set_cycle(0.01, self.callback)


def test_a_failing_cycle_shuts_the_context_down_and_exits_with_1(context):
    node = _node(context, "failing", False)
    calls = []

    def cycle() -> None:
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("bug in the cycle")

    with pytest.raises(SystemExit) as exit_info, clock_followed(node, cycle_of=_Owner(cycle)):
        assert _wait(lambda: not context.ok(), timeout=3.0)
    assert exit_info.value.code == 1
    assert len(calls) == 3  # no cycle after the failing one
    node.destroy_node()


def test_a_stopped_follower_joins_its_thread(context):
    node = _node(context, "stopping", True)
    follower = ClockFollower([node])
    follower.set_cycle(PERIOD, lambda: None)
    follower.start()
    thread = follower._thread
    assert isinstance(thread, threading.Thread) and thread.is_alive()
    follower.stop()
    assert not thread.is_alive() and follower.node is None
    node.destroy_node()
