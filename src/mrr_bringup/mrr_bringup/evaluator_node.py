"""The demo's live evaluator: a node of its own beside the graph under test, for one run.

It plays the two roles the supervisor must not: it hands the goal to ``/mrr/open_door``
(perception: the knob pose comes from the scene, :mod:`mrr_sim.scenario`) and it follows
``/sim/door`` for the true door angle and the knob wrench from the grasp constraint
(evaluation, :mod:`mrr_bringup.evaluation`). Until the goal it also watches ``/joint_states``
and the module states, to tell when the graph is up and healthy.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from mrr_bringup.evaluation import RunRecord


class RunEvaluator:
    """An rclpy node of its own context: action client, /sim/door, /joint_states, services.

    Args:
        urdf: the arm's URDF, published on ``/robot_description`` (latched).
        modules: the arm's CAN modules, whose states say when the graph is healthy.
        wrist_node: the DAUJ's group node, "" when the arm has none.
    """

    def __init__(
        self,
        urdf: str,
        modules: Sequence[str],
        wrist_node: str = "/mrr/wrist",
        *,
        follow_joint_truth: bool = False,
    ) -> None:
        from geometry_msgs.msg import PoseStamped  # noqa: F401 - the goal's field type
        from mrr_ros_common.background import BackgroundNode
        from mrr_ros_common.cycle_inputs import CycleInputs
        from rclpy.action import ActionClient
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String
        from std_srvs.srv import Trigger

        from mrr_msgs.action import OpenDoor
        from mrr_msgs.msg import DoorState, ModuleState, WristState
        from mrr_msgs.srv import Snapshot

        self.OpenDoor = OpenDoor
        # Its own context, spun by a background thread until close().
        self._background = BackgroundNode("demo")
        self.context = self._background.context
        self.node = self._background.node
        self.executor = self._background.executor
        self.record = RunRecord()
        self._lock = threading.Lock()
        self.joint_states_seen = 0
        best_effort = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
        # Everything it follows is taken every 50 ms (depth 50 holds 200 ms of a 250 Hz topic)
        # rather than dispatched message by message: this process shares the graph's 2 cores.
        self._inputs = CycleInputs(self.node)
        self._inputs.subscribe(DoorState, "/sim/door", self._on_door, best_effort)
        if follow_joint_truth:  # the fault campaign: how far each joint moved after a fault
            self._inputs.subscribe(
                JointState, "/sim/joint_states", self._on_joint_truth, best_effort
            )
        # The goal's feedback from its topic, not through the action client's callback: rclpy
        # takes one feedback message per wake and forgets a goal's callback once its result is
        # in, so when this process lags (it runs beside the graph's busy processes) the last
        # stage changes, the release among them, were lost and the last pull ran to the end.
        self._inputs.subscribe(
            OpenDoor.Impl.FeedbackMessage,
            "/mrr/open_door/_action/feedback",
            self.on_feedback,
            QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE),
        )
        # Until the goal only (stop_startup_watch): /joint_states says the supervisor runs, the
        # module states that every module is healthy. What the run is judged on besides
        # /sim/door is read from the bag afterwards (read_bag_series).
        self._startup_subs = [
            self._inputs.subscribe(JointState, "/joint_states", self._on_joints, best_effort)
        ]
        # Health of every module as its driver reports it: (time healthy since, or None; text).
        self.health: dict[str, tuple[float | None, str]] = {}
        lost = ModuleState.STATUS_MODULE_LOST
        for module in modules:
            sub = self._inputs.subscribe(
                ModuleState,
                f"/mrr/{module}/state",
                lambda m, name=module: self._on_health(
                    name, not (m.fault_code or m.status & lost), m.fault_message
                ),
                best_effort,
            )
            self._startup_subs.append(sub)
        if wrist_node:  # the DAUJ's group node, when the arm has one
            sub = self._inputs.subscribe(
                WristState,
                f"{wrist_node}/state",
                lambda m: self._on_health(
                    "wrist", m.mode != ModuleState.MODE_FAULT and not m.fault_code, m.fault_message
                ),
                best_effort,
            )
            self._startup_subs.append(sub)
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self._description = self.node.create_publisher(String, "/robot_description", latched)
        self.node.create_timer(0.05, self._inputs.take)
        self._description.publish(String(data=urdf))
        self.clear_fault = {
            m: self.node.create_client(Trigger, f"/mrr/{m}/clear_fault") for m in modules
        }
        self._clearing: dict[str, object] = {}
        self.action = ActionClient(self.node, OpenDoor, "/mrr/open_door")
        self.snapshot = self.node.create_client(Snapshot, "/sim/snapshot")

    def _on_door(self, msg) -> None:
        f = msg.knob_wrench.force
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        with self._lock:
            self.record.door.append((t, msg.angle, f.x, f.y, f.z, msg.velocity))
            self.record.knob_force_peaks.append((t, float(msg.knob_force_peak)))

    def _on_joint_truth(self, msg) -> None:
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        with self._lock:
            if not self.record.joint_truth_names:
                self.record.joint_truth_names = list(msg.name)
            self.record.joint_truth.append((t, tuple(msg.position)))

    def _on_joints(self, _msg) -> None:
        with self._lock:
            self.joint_states_seen += 1

    def _on_health(self, name: str, healthy: bool, message: str) -> None:
        with self._lock:
            since, _ = self.health.get(name, (None, ""))
            if healthy:
                self.health[name] = (since if since is not None else time.monotonic(), "")
            else:
                self.health[name] = (None, message or "not healthy")

    def ready(self, expected: int, hold: float = 1.0) -> bool:
        """Every module (and the wrist) healthy for ``hold`` s."""
        now = time.monotonic()
        with self._lock:
            return len(self.health) >= expected and all(
                since is not None and now - since >= hold for since, _ in self.health.values()
            )

    def clear_faults(self) -> None:
        """Ask every faulted driver to clear its fault (start-up stalls latch MODULE_LOST)."""
        from std_srvs.srv import Trigger

        with self._lock:
            faulted = [n for n, (since, _) in self.health.items() if since is None]
        for name in faulted:
            client = self.clear_fault.get(name)
            pending = self._clearing.get(name)
            if client is None or (pending is not None and not pending.done()):
                continue
            if client.service_is_ready():
                self._clearing[name] = client.call_async(Trigger.Request())

    def stop_startup_watch(self) -> None:
        """Stop following /joint_states and the module states, before the goal.

        The result names a faulted module, and the bag holds the rest. Eight 250 Hz topics cost
        this process about a third of a core of this host, and each publisher one more delivery
        per message: CPU the graph under test needs.
        """
        subs, self._startup_subs = self._startup_subs, []
        for sub in subs:
            self.in_executor(lambda sub=sub: self._inputs.unsubscribe(sub))

    def unhealthy(self) -> str:
        """The modules not (yet) healthy, with their reasons."""
        with self._lock:
            return "; ".join(f"{n}: {m}" for n, (s, m) in self.health.items() if s is None)

    def on_feedback(self, msg) -> None:
        """One OpenDoor feedback message (goal id and feedback); one goal runs per graph."""
        stage = msg.feedback.stage
        modes = tuple(int(m) for m in msg.feedback.joint_modes)
        # the supervisor's cycle time (sim time), not when it reached this process: under
        # real-time scheduling of the graph this process receives it tens of ms late
        now = msg.feedback.stamp.sec + msg.feedback.stamp.nanosec * 1e-9
        with self._lock:
            if not self.record.stage_changes or self.record.stage_changes[-1][1] != stage:
                self.record.stage_changes.append((now, stage))
            if not self.record.mode_changes or self.record.mode_changes[-1][1] != modes:
                self.record.mode_changes.append((now, modes))

    def door_angle(self) -> float | None:
        """The latest true door angle of ``/sim/door``, rad (None before the first sample)."""
        with self._lock:
            return self.record.door[-1][1] if self.record.door else None

    def door_stamp(self) -> float | None:
        """The sim time of the latest ``/sim/door`` sample, s (None before the first)."""
        with self._lock:
            return self.record.door[-1][0] if self.record.door else None

    def stage(self) -> str:
        """The task's latest stage as the action feedback reported it ("" before any)."""
        with self._lock:
            return self.record.stage_changes[-1][1] if self.record.stage_changes else ""

    def live_record(self) -> RunRecord:
        """A copy of what was followed live: the door (with its knob-force peaks), the stages.

        The stage and the mode changes, as the action feedback reported them.

        The commanded pull and the joint torques are left empty: they come from the bag
        (:func:`mrr_bringup.evaluation.read_bag_series`).
        """
        with self._lock:
            return RunRecord(
                list(self.record.door),
                [],
                list(self.record.stage_changes),
                list(self.record.mode_changes),
                knob_force_peaks=list(self.record.knob_force_peaks),
                joint_truth=list(self.record.joint_truth),
                joint_truth_names=list(self.record.joint_truth_names),
            )

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 10.0) -> Any:
        """Call service ``name`` from this (non-executor) thread and wait for its response.

        Raises:
            TimeoutError: no such service, or no answer within ``timeout`` s.
        """
        return self._background.call(srv_type, name, request, timeout)

    def in_executor(self, fn: Callable[[], Any]) -> Any:
        """Run ``fn`` on the executor's thread; returns an rclpy Future of its result.

        rclpy's ActionClient registers a pending goal or result request only after sending it;
        called from another thread, a reply the spinning thread handles in between is dropped
        ("Ignoring unexpected goal response") and the caller waits for nothing.
        """
        from rclpy.task import Future

        out = Future()

        def call() -> None:
            out.set_result(fn())

        self.executor.create_task(call)
        return out

    def close(self) -> None:
        """Stop the background spin and destroy the node and its context."""
        self._background.close()
