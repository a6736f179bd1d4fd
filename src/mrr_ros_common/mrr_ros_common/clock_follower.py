"""A node's /clock and its control cycle, on a thread of their own outside the node's executor.

rclpy's single-threaded executor rebuilds its wait set in Python on every wake, over every
entity of the node: parameter services, the node's own services and clients, the QoS event
handlers of each publisher. On this 2-core virtual machine a wake costs 0.4 ms for a node with
a timer and nothing else, and 0.65 ms with ten publishers, ten clients and five services
(a throwaway benchmark: one node, a 250 Hz timer, 5 s), where a bare ``time.sleep`` loop costs
0.07 ms. With ``use_sim_time`` the node's ``TimeSource`` also subscribes to /clock on the node
itself, so its executor woke for every /clock message as well as for the cycle timer.

:class:`ClockFollower` moves both off the executor:

* **/clock**: one helper node per process (``<name>_clock``: no parameter services, no rosout,
  in no executor) holds the /clock subscription; a daemon thread waits on that subscription
  alone (an rcl wait set of one subscription and one guard condition, as rclpy's executors
  build theirs, through ``rclpy_implementation``) and takes what comes. The clocks of the
  followed nodes are attached to a ``TimeSource`` fed from there; they keep ROS time active and
  their ``use_sim_time`` parameter. Timers those nodes keep on ROS time still fire on the
  clock's updates (rclpy's clock jump callbacks).
* **the cycle** (:meth:`set_cycle`): on sim time the cycle runs on the same thread, right
  after the /clock message that reaches its deadline, so sim-time pacing is kept and a cycle
  costs no wake of its own. Without sim time it runs on the thread against the monotonic
  clock, on absolute deadlines.

The cycle then runs beside the node's executor: the node guards what both touch with a lock
(what ros2_control's controller manager does between its update loop and its services). An
exception in the cycle is logged, stops the follower and shuts the context down, so the process
ends as it did when the cycle was a timer callback; :func:`clock_followed` then exits with 1.

Moving a node's clock uses ``Node._time_source`` (rclpy has no public way to give a node's
clock another time source); on an rclpy without it, the node keeps its own subscription
(correct, only dearer).

Measured with ``benchmarks/bench_graph.py`` (the demo graph idling at the door, 125 Hz), the
whole graph took 183 % of the two cores before, 143 % with the helper spun by an executor of
its own, 127 % with this wait; at 250 Hz 185 % before, 154 % now (the drivers at 239-242 Hz,
the supervisor at 245 Hz).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Protocol

from rclpy.clock import ROSClock
from rclpy.executors import ExternalShutdownException
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.time_source import CLOCK_TOPIC, TimeSource
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock

from mrr_ros_common.executors import ignore_shutdown_race
from mrr_ros_common.periodic import run_periodic

#: How long the follower's wait lasts at most, s (a stop request also wakes it at once).
SPIN_TIMEOUT = 0.1
#: /clock as rclpy's own TimeSource subscribes to it.
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


def follows_sim_time(node: Node) -> bool:
    """Whether ``node`` runs on sim time (its clock's ROS time is active: ``use_sim_time``)."""
    clock = node.get_clock()
    return isinstance(clock, ROSClock) and clock.ros_time_is_active


class ClockFollower:
    """/clock for the clocks of ``nodes``, and optionally their cycle, on one thread.

    Args:
        nodes: nodes of one context; the clocks of those on sim time move here. The first
            names the helper node (``<name>_clock`` in its namespace) and logs.

    Call :meth:`start` after construction (and after :meth:`set_cycle`), :meth:`stop` before
    the nodes are destroyed; or use :func:`clock_followed`.
    """

    def __init__(self, nodes: Sequence[Node]) -> None:
        if not nodes:
            raise ValueError("ClockFollower needs at least one node")
        self._owner = nodes[0]
        self._context = self._owner.context
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._cycle: Callable[[], None] | None = None
        self._period_ns = 0
        self._deadline_ns: int | None = None
        self.error: BaseException | None = None
        self.node: Node | None = None
        self._subscription: Subscription | None = None
        self._wake: GuardCondition | None = None
        self._source = TimeSource()
        self.moved = 0
        on_sim_time = [node for node in nodes if follows_sim_time(node)]
        if not on_sim_time:
            return
        self._source.ros_time_is_active = True
        for node in on_sim_time:
            own = getattr(node, "_time_source", None)
            if own is None:
                continue
            own.detach_node()
            self._source.attach_clock(node.get_clock())
            self.moved += 1
        self.node = Node(
            f"{self._owner.get_name()}_clock",
            namespace=self._owner.get_namespace(),
            context=self._context,
            start_parameter_services=False,
            enable_rosout=False,
            use_global_arguments=False,
        )
        # Taken by this thread's own wait, not by an executor (the helper is in none): a wake
        # of the executor cost 0.4 ms here, this wait on one subscription about a tenth of it.
        self._subscription = self.node.create_subscription(
            Clock, CLOCK_TOPIC, self._on_clock, CLOCK_QOS
        )
        self._wake = self.node.create_guard_condition(lambda: None)

    @property
    def on_sim_time(self) -> bool:
        """Whether the followed clocks run on /clock (some node was on sim time)."""
        return self.node is not None

    @property
    def period(self) -> float:
        """The cycle's period, s (0 without a cycle); settable while running."""
        return self._period_ns * 1e-9

    @period.setter
    def period(self, value: float) -> None:
        if not value > 0.0:
            raise ValueError(f"cycle period must be positive, not {value!r}")
        self._period_ns = round(value * 1e9)

    def set_cycle(self, period: float, callback: Callable[[], None]) -> None:
        """Run ``callback`` every ``period`` s (sim time on sim time) on the follower's thread."""
        self.period = period
        self._cycle = callback

    def take_over_timer(self, node: Node, timer: Timer, callback: Callable[[], None]) -> None:
        """Run ``callback`` here at ``timer``'s period, and destroy ``timer`` (of ``node``)."""
        self.set_cycle(timer.timer_period_ns * 1e-9, callback)
        node.destroy_timer(timer)

    def start(self) -> None:
        """Start the thread (nothing to do without sim time and without a cycle)."""
        if self._thread is not None:
            return
        if self._subscription is not None:
            target = self._spin
        elif self._cycle is not None:
            target = self._run_on_wall_clock
        else:
            return
        self._thread = threading.Thread(target=self._guarded, args=(target,), daemon=True)
        self._thread.name = "clock"
        self._thread.start()

    def _guarded(self, target: Callable[[], None]) -> None:
        try:
            with ignore_shutdown_race(self._context):
                target()
        except ExternalShutdownException:
            pass
        except Exception as exc:  # a bug in the cycle: end the process as the executor did
            self.error = exc
            self._owner.get_logger().fatal(f"control cycle failed, shutting down: {exc!r}")
            self._context.try_shutdown()

    def _spin(self) -> None:
        """Wait on the /clock subscription alone, take what came, repeat."""
        sub, wake = self._subscription, self._wake
        assert sub is not None and wake is not None
        timeout_ns = round(SPIN_TIMEOUT * 1e9)
        with self._context.handle:
            wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, self._context.handle)
        while not self._stop.is_set() and self._context.ok():
            with sub.handle, wake.handle:
                wait_set.clear_entities()
                wait_set.add_subscription(sub.handle)
                wait_set.add_guard_condition(wake.handle)
                wait_set.wait(timeout_ns)
            while not self._stop.is_set():
                with sub.handle:
                    taken = sub.handle.take_message(Clock, False)
                if taken is None:
                    break
                self._on_clock(taken[0])

    def _on_clock(self, msg: Clock) -> None:
        self._source.clock_callback(msg)
        if self._cycle is None:
            return
        now = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if self._deadline_ns is None or now < self._deadline_ns - self._period_ns:
            # the first cycle, or sim time went back (a reset): start the schedule again
            self._deadline_ns = now
        if now < self._deadline_ns:
            return
        self._deadline_ns += self._period_ns
        if self._deadline_ns <= now:  # more than a period late: no burst of cycles
            self._deadline_ns = now + self._period_ns
        self._cycle()

    def _run_on_wall_clock(self) -> None:
        assert self._cycle is not None
        run_periodic(lambda: self.period, self._cycle, self._stop, self._context.ok)

    def stop(self) -> None:
        """Stop the thread (bounded wait) and destroy the helper node."""
        self._stop.set()
        if self._wake is not None:
            self._wake.trigger()
        if self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout=2 * SPIN_TIMEOUT + 1.0)
        self._thread = None
        self._subscription = None
        self._wake = None
        if self.node is not None:
            self.node.destroy_node()
            self.node = None


class CycleOwner(Protocol):
    """A node whose cycle can move onto a :class:`ClockFollower`'s thread."""

    def run_cycle_on(self, follower: ClockFollower) -> None:
        """Give the cycle to ``follower`` (:meth:`ClockFollower.set_cycle`)."""


@contextmanager
def clock_followed(*nodes: Node, cycle_of: CycleOwner | None = None) -> Iterator[ClockFollower]:
    """Around a node's spin: ``nodes`` follow /clock, and ``cycle_of``'s cycle runs, on one thread.

    Exits with 1 (``SystemExit``) when the cycle failed.
    """
    follower = ClockFollower(nodes)
    if cycle_of is not None:
        cycle_of.run_cycle_on(follower)
    follower.start()
    try:
        yield follower
    finally:
        follower.stop()
    if follower.error is not None:
        raise SystemExit(1)
