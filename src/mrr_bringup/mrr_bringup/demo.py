"""The main job: bring the whole graph up headless, open the door, record, and report.

One *run* is one graph bring-up (sim, six joint drivers, wrist, supervisor, recorder, as in
``config/graph.yaml``) on one door, one ``/mrr/open_door`` goal, one bag. Runs are independent:
each starts from the sim's initial state and has its own CAN port (UDP multicast, TTL 0), so
nothing of one run leaks into the next, nor into anyone else's graph on the same host.

This process plays two roles the supervisor must not: *perception* (the knob pose handed to the
goal is computed from the sim's own door parameters and cart placement) and *evaluation* (it
subscribes to ``/sim/door`` for the true door angle and the knob wrench from the grasp
constraint). The supervisor itself never sees either. The rest of what a run is judged on (the
commanded pull, the joint torques) is read from the run's bag once it is closed: live, those
250 Hz topics took CPU from the graph under test.

Evaluation of a run, from ``/sim/door`` (the knob wrench is what the gripper applies to the
knob, in ``tool``; the pull is along -y of ``tool``):

* steady pulling: the samples of each ``pull`` stage from ``STEADY_AFTER`` s after the door
  began to move in it (its true speed above ``MOVING_SPEED_DEG``) once its joints were in the
  pull's working modes (the action feedback's ``joint_modes`` stopped changing), to the end of
  the stage. Neither the breakaway of a door at rest, while its friction holds it, nor the mode
  switch into the pull (the joints do not switch at the same instant), is steady pulling;
* ``mean_knob_force_along_pull_n``: mean of -f_y over steady pulling;
* ``mean_commanded_force_n``: mean of the commanded pull (``/mrr/supervisor/wrench_command``,
  -f_y) over the same samples; with the supervisor's ``task.pull_speed`` it is below the goal's
  ``pull_force_n``, the most it may pull with. ``along_pull_error_pct`` compares the two means;
* ``peak_internal_force_n``: the largest |(f_x, f_z)| (the knob force orthogonal to the pull
  axis) over the same samples, and ``internal_force_p95_n`` its 95th percentile;
  ``internal_force_pct`` is the peak in percent of the mean commanded force;
* ``door_angle_deg``: the final true door angle; ``success`` needs the action to succeed and the
  true angle to be within ``ANGLE_TOLERANCE_DEG`` of the target.

:func:`run_demo` is ``./mrr demo`` (``make demo``); :func:`run_case` is the unit the sweep uses.
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import IO, Any

import numpy as np
from mrr_supervisor.placement import torque_figures

from mrr_bringup.bringup import Graph, ProcessSpec, load_graph, with_can_port
from mrr_bringup.exceptions import MrrError
from mrr_bringup.progress import DoorProgress

#: Samples of the pull stage this long after the door began to move in it are steady, s.
STEADY_AFTER = 1.0
#: The door counts as moving above this true speed, deg/s.
MOVING_SPEED_DEG = 1.0
#: Design Theta1_0 of the cart placement (App. B's elbowink2.m: 63 deg with Theta2_0 = -45
#: deg), deg. It leaves the wrist pitch at 6.6 deg, where the DAUJ's J2 J1 has condition number
#: 8 (singular at the straight wrist, DIGEST erratum 4). 52 deg (pitch 15 deg, condition 3.3)
#: was tried: the force run's internal knob force did not improve (p95 32 N against 22-52 N).
PLACEMENT_THETA1_DEG = 63.0
#: Default initial placement (thesis 5.4.2 Phi_0), deg: the best of the placement study
#: (``mrr_supervisor/benchmarks/sweep.py --only placement``). The gripper faces the door, so the
#: wrist yaw starts at minus the waist angle, here +25 deg, and turns toward 0 as the door opens:
#: the DAUJ stays clear of its straight-wrist singularity (erratum 4), where its Jacobian
#: (condition number up to 9) magnifies the motors' residual friction and inertia into the
#: wrist torques. From 0 deg the pull crosses it and the internal knob force is 30-55 % of the
#: pull; at -30 deg (the thesis's) the wrist would start on its +30 deg limit (6.2).
WAIST_START_DEG = -25.0
#: The true door angle may fall this short of the target for a run to count as reaching it, deg.
ANGLE_TOLERANCE_DEG = 1.0
#: Time allowed for the graph to come up (executables, discovery, first module states), s.
STARTUP_TIMEOUT = 60.0


class DemoError(MrrError):
    """A run could not be carried out (graph did not come up, a process died, a timeout)."""


@dataclass(frozen=True)
class DoorCase:
    """The world of one run (parameters of the sim only).

    Attributes:
        knob_radius: r, hinge to knob, m.
        friction_moment: M_f, pivot friction moment, N·m.
        waist_start_deg: thesis 5.4.2 initial placement: the cart stands so that the arm meets
            the handle point with this waist angle (elbowink3.m: Phi_0), deg. Default
            :data:`WAIST_START_DEG`.
    """

    knob_radius: float = 0.8
    friction_moment: float = 18.0
    waist_start_deg: float = WAIST_START_DEG


@dataclass(frozen=True)
class RunSpec:
    """One door-opening run.

    Attributes:
        name: run name (bag directory name and log prefix).
        strategy: ``force``, ``multimode`` or ``position``.
        door: the world.
        pull_force: commanded pull, N.
        target_deg: target door angle, deg.
        radius_estimate: position baseline only: the radius it assumes, m.
        active_joint: multimode only: "" for the thesis default.
    """

    name: str
    strategy: str
    door: DoorCase = field(default_factory=DoorCase)
    pull_force: float = 30.0
    target_deg: float = 30.0
    radius_estimate: float = 0.0
    active_joint: str = ""


# ------------------------------------------------------------------------------ perception
def cart_placement(door: DoorCase, assembly: str = "thesis_arm") -> tuple[float, float, float]:
    """Cart pose (x, y, yaw) in the sim's world for ``door`` (thesis App. B, elbowink3.m).

    The App. B placement puts the waist axis at H_0 + LL (cos Phi_0, sin Phi_0) with the handle
    point H_0 = (c, a) in front of the knob; Phi_0 = ``waist_start_deg``. The cart's heading
    is the App. B one for every Phi_0 (the thesis turns the arm's waist, not the cart).
    """
    import mrr_description
    from mrr_sim.door import DoorParams
    from mrr_sim.world import app_b_placement

    params = DoorParams(knob_radius=door.knob_radius, friction_moment=door.friction_moment)
    arm = mrr_description.get_assembly(assembly)
    placement = app_b_placement(arm, params, math.radians(PLACEMENT_THETA1_DEG))
    c = float(
        np.linalg.norm(
            np.array(arm.frame_positions["tool"]) - np.array(arm.frame_positions["wrist_center"])
        )
    )
    reach = placement.cart.x - c  # LL
    phi0 = math.radians(door.waist_start_deg)
    return (
        c + reach * math.cos(phi0),
        door.knob_radius + reach * math.sin(phi0),
        placement.cart.yaw,
    )


def knob_pose_in_base(
    cart: tuple[float, float, float], knob_radius: float, knob_height: float
) -> np.ndarray:
    """Grasp pose of ``tool`` at the closed door's knob, in ``mrr_base`` (4x4).

    The sim's door (mrr_sim.door): hinge at the world origin, closed panel in the plane x = 0
    along +y, knob K = (0, r, H) on its +x face. The grasp frame has +y into the door (world
    -x) and z up, so x = y cross z = world +y.
    """
    x, y, yaw = cart
    c, s = math.cos(yaw), math.sin(yaw)
    R_world_base = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    R_world_tool = np.column_stack([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    g = np.eye(4)
    g[:3, :3] = R_world_base.T @ R_world_tool
    g[:3, 3] = R_world_base.T @ (np.array([0.0, knob_radius, knob_height]) - np.array([x, y, 0]))
    return g


# ------------------------------------------------------------------------------ graph
def graph_for_run(
    graph_file: Path,
    run: RunSpec,
    bag_dir: Path,
    can_port: int,
    cart: tuple[float, float, float],
) -> list[ProcessSpec]:
    """The graph of ``graph_file`` with this run's door, cart, CAN port and bag directory."""
    out: list[ProcessSpec] = []
    for spec in load_graph(graph_file):
        extra: list[tuple[str, Any]] = []
        if spec.package == "mrr_sim" and spec.executable == "sim":
            extra += [
                ("door.knob_radius", float(run.door.knob_radius)),
                # the knob sits 0.1 m in from the free edge at least (the sim's 0.9 m door
                # holds knobs up to 0.8 m; the sweep's 1.0 m door is 1.1 m wide)
                ("door.width", max(0.9, float(run.door.knob_radius) + 0.1)),
                ("door.friction_moment", float(run.door.friction_moment)),
                ("cart.x", float(cart[0])),
                ("cart.y", float(cart[1])),
                ("cart.yaw", float(cart[2])),
                ("arm.waist_start", math.radians(run.door.waist_start_deg)),
            ]
        elif spec.package == "mrr_bringup" and spec.executable == "recorder":
            extra += [("output", str(bag_dir)), ("recording", True)]
        out.append(replace(spec, parameters=(*spec.parameters, *extra)))
    return with_can_port(out, can_port)  # the bus as `./mrr bringup` sets it


def _sim_param(graph_file: Path, name: str, default: Any) -> Any:
    """A parameter of the sim in the graph (e.g. ``door.knob_height``), as the sim gets it.

    The graph entry's own ``parameters`` win over its params files, and a later params file
    over an earlier one, as on the command line the graph builds.
    """
    import yaml

    value = default
    for spec in load_graph(graph_file):
        if spec.package != "mrr_sim":
            continue
        for path in spec.params_files:
            data = yaml.safe_load(path.read_text()) or {}
            for section in data.values():
                params = (section or {}).get("ros__parameters", {})
                if name in params:
                    value = params[name]
        value = dict(spec.parameters).get(name, value)
    return value


# ------------------------------------------------------------------------------ evaluation
@dataclass
class RunRecord:
    """What the evaluator saw during one run.

    Every time is on the graph's clock (sim time, s), from the stamps the publishers put on
    their messages: when a message reached the evaluator does not matter.
    """

    door: list[tuple[float, ...]] = field(default_factory=list)
    # (sim time s, angle rad, fx, fy, fz, velocity rad/s) of /sim/door
    commands: list[tuple[float, float]] = field(default_factory=list)
    # (time, commanded pull along -y of tool N) of /mrr/supervisor/wrench_command
    stage_changes: list[tuple[float, str]] = field(default_factory=list)  # (time, stage)
    # (time, joint modes) of the action feedback, each time the modes change
    mode_changes: list[tuple[float, tuple[int, ...]]] = field(default_factory=list)
    efforts: list[tuple[float, list[float]]] = field(default_factory=list)  # (time, tau)
    joint_names: list[str] = field(default_factory=list)


def steady_mask(
    times: np.ndarray,
    stage_changes: Sequence[tuple[float, str]],
    door_times: np.ndarray,
    door_speed: np.ndarray,
    mode_changes: Sequence[tuple[float, tuple[int, ...]]],
) -> np.ndarray:
    """Which sample times fall in steady pulling (see the module docstring).

    Args:
        times: the samples' times, s (all times on one clock: the graph's).
        stage_changes: (time, stage) of the task.
        door_times: times of the door's speed samples, s.
        door_speed: the door's true speed at ``door_times``, rad/s.
        mode_changes: (time, joint modes) each time the joint modes changed.
    """
    mask = np.zeros(len(times), dtype=bool)
    moving_speed = math.radians(MOVING_SPEED_DEG)
    for k, (t0, stage) in enumerate(stage_changes):
        if stage != "pull":
            continue
        t1 = stage_changes[k + 1][0] if k + 1 < len(stage_changes) else math.inf
        # the pull is engaged when its joints took the modes it ends with
        switched = [w for w, _ in mode_changes if t0 <= w < t1]
        engaged = max(switched, default=t0)
        moving = (door_times >= engaged) & (door_times < t1) & (np.abs(door_speed) > moving_speed)
        if not moving.any():
            continue  # the door never moved in this pull: nothing steady in it
        mask |= (times >= float(door_times[moving][0]) + STEADY_AFTER) & (times < t1)
    return mask


def evaluate(record: RunRecord, pull_force: float) -> dict[str, float]:
    """Knob-force figures of the steady pull (see the module docstring)."""
    out = {
        "mean_knob_force_along_pull_n": float("nan"),
        "peak_internal_force_n": float("nan"),
        "steady_samples": 0,
    }
    if not record.door:
        return out
    d = np.array(record.door)
    door_t, door_speed = d[:, 0], d[:, 5]
    mask = steady_mask(door_t, record.stage_changes, door_t, door_speed, record.mode_changes)
    out["steady_samples"] = int(mask.sum())
    if mask.any():
        along = -d[mask, 3]
        internal = np.hypot(d[mask, 2], d[mask, 4])
        commanded = float("nan")  # multimode and position command no force
        if record.commands:
            c = np.array(record.commands)
            mean = float(np.interp(door_t[mask], c[:, 0], c[:, 1]).mean())
            if mean > 0.0:
                commanded = mean
        out["mean_commanded_force_n"] = commanded
        out["mean_knob_force_along_pull_n"] = float(along.mean())
        out["peak_internal_force_n"] = float(internal.max())
        out["internal_force_p95_n"] = float(np.percentile(internal, 95))
        if commanded > 0.0:
            out["along_pull_error_pct"] = float(100.0 * (along.mean() - commanded) / commanded)
            out["internal_force_pct"] = float(100.0 * internal.max() / commanded)
    if record.efforts:
        t = np.array([w for w, _ in record.efforts])
        tau = np.array([e for _, e in record.efforts])
        m = steady_mask(t, record.stage_changes, door_t, door_speed, record.mode_changes)
        if m.any():
            # thesis 5.4.2's two placement criteria, per joint (mrr_supervisor.placement)
            try:
                torques = torque_figures(record.joint_names, tau[m])
            except ValueError as err:  # a non-finite effort in the bag: report, don't guess
                out["torque_figures_error"] = str(err)
            else:
                out["torque_fluctuation_nm"] = torques.p2p
                out["torque_peak_nm"] = torques.peak
                out["torque_std_nm"] = torques.std
    return out


def read_bag_series(
    bag: Path,
) -> tuple[list[tuple[float, float]], list[tuple[float, list[float]]], list[str]]:
    """The commanded pull and the arm's joint torques of a run, from its bag.

    Args:
        bag: the run's bag directory (finalised).

    Returns:
        ``(commands, efforts, joint_names)`` as :class:`RunRecord` holds them, at the
        supervisor's header stamps (sim time): (time, -f_y of
        ``/mrr/supervisor/wrench_command``), and (time, efforts) of each ``/joint_states``
        naming the six arm joints, with their names. Empty without a bag (a graph without the
        recorder): the figures that need them are then left out of the summary.
    """
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from mrr_bringup.recorder import bag_files, is_finalised

    commands: list[tuple[float, float]] = []
    efforts: list[tuple[float, list[float]]] = []
    names: list[str] = []
    topics = ["/joint_states", "/mrr/supervisor/wrench_command"]
    for path in bag_files(bag) if bag.is_dir() else []:
        if not is_finalised(path):
            continue
        with path.open("rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _schema, channel, _message, msg in reader.iter_decoded_messages(topics=topics):
                t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                if channel.topic == "/joint_states":
                    if len(msg.name) == 6 and len(msg.effort) == 6:
                        names = list(msg.name)
                        efforts.append((t, list(msg.effort)))
                else:
                    commands.append((t, -msg.wrench.force.y))
    commands.sort()
    efforts.sort(key=lambda e: e[0])
    return commands, efforts, names


class _Evaluator:
    """An rclpy node of its own context: action client, /sim/door, /joint_states, services."""

    def __init__(self, urdf: str, modules: Sequence[str], wrist_node: str = "/mrr/wrist") -> None:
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
        with self._lock:
            return self.record.door[-1][1] if self.record.door else None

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
        self._background.close()


def _wait(condition: Callable[[], object], timeout: float, what: str, alive: Callable[[], None]):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        alive()
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    raise DemoError(f"timed out after {timeout:.0f} s waiting for {what}")


def _can_port(index: int) -> int:
    """A UDP port of this run's own for the CAN multicast group (TTL 0)."""
    return 44000 + (os.getpid() * 7 + index * 131) % 4000


def run_case(
    run: RunSpec,
    out_dir: Path,
    graph_file: Path,
    *,
    index: int = 0,
    snapshot: Path | None = None,
    log: IO[str] | None = None,
    result_timeout: float = 240.0,
    progress: DoorProgress | None = None,
) -> dict[str, Any]:
    """Bring the graph up, run one goal, evaluate it, stop the graph (finalising the bag).

    ``progress``, when given, is told the start-up steps, each stage change and the true door
    angle while the goal runs (:mod:`mrr_bringup.progress`).

    Returns:
        The run's summary entry (the keys of ``summary.json``, plus diagnostics).

    Raises:
        DemoError: the graph did not come up, a process died, or no result came in time.
    """
    import mrr_description
    import pinocchio as pin

    out_dir.mkdir(parents=True, exist_ok=True)
    bag_dir = out_dir / run.name
    if bag_dir.exists() and any(bag_dir.iterdir()):
        raise DemoError(f"bag directory {bag_dir} exists and is not empty; remove it first")
    # A DDS domain of the run's own (101..109: between ./mrr's 1..100 and the tests' 110..229):
    # `./mrr` processes of one checkout share a domain, and a second supervisor on it would
    # answer our goal too.
    os.environ["ROS_DOMAIN_ID"] = str(101 + (os.getpid() + index) % 9)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    assembly = str(_sim_param(graph_file, "assembly", "thesis_arm"))
    cart = cart_placement(run.door, assembly)
    knob_height = float(_sim_param(graph_file, "door.knob_height", 1.01))
    specs = graph_for_run(graph_file, run, bag_dir, _can_port(index), cart)
    log_dir = out_dir / "logs" / run.name
    log_dir.mkdir(parents=True, exist_ok=True)
    sink = log or (log_dir.parent / f"{run.name}.log").open("w")
    graph = Graph(specs, log_dir=log_dir, out=sink)
    evaluator: _Evaluator | None = None
    started = time.monotonic()
    try:
        graph.start()
        if progress is not None:
            progress.note("graph started; waiting for every module to report healthy")

        def alive() -> None:
            dead = graph.first_exited()
            if dead is not None:
                raise DemoError(
                    f"process '{dead}' exited during run '{run.name}'; see {log_dir}/{dead}.log"
                )

        from mrr_supervisor.endpoints import EndpointKind, build_endpoints

        arm = mrr_description.get_assembly(assembly)
        # the nodes the supervisor talks to: a group node (the DAUJ's wrist node) if any
        endpoints = build_endpoints(arm.joint_names, {j.name: j.can_modules for j in arm.joints})
        groups = [e.node for e in endpoints if e.kind is EndpointKind.GROUP]
        evaluator = _Evaluator(arm.urdf(), arm.can_module_names, groups[0] if groups else "")
        ev = evaluator
        _wait(ev.action.server_is_ready, STARTUP_TIMEOUT, "the open_door server", alive)

        def healthy() -> bool:
            ev.clear_faults()
            return ev.ready(len(arm.can_module_names) + len(groups))

        try:
            _wait(
                lambda: ev.joint_states_seen > 10 and ev.door_angle() is not None and healthy(),
                STARTUP_TIMEOUT,
                "every module healthy and the sim running",
                alive,
            )
        except DemoError as exc:
            raise DemoError(f"{exc}: {ev.unhealthy() or 'no module states'}") from None
        ev.stop_startup_watch()
        if progress is not None:
            progress.note("every module healthy; sending the goal")
        time.sleep(1.0)  # the recorder discovers topics every 0.2 s
        goal = ev.OpenDoor.Goal()
        knob = knob_pose_in_base(cart, run.door.knob_radius, knob_height)
        goal.knob_pose.header.frame_id = "mrr_base"
        p, o = goal.knob_pose.pose.position, goal.knob_pose.pose.orientation
        p.x, p.y, p.z = (float(v) for v in knob[:3, 3])
        o.x, o.y, o.z, o.w = (float(v) for v in pin.Quaternion(knob[:3, :3]).coeffs())
        goal.pull_force = float(run.pull_force)
        goal.target_angle = math.radians(run.target_deg)
        goal.strategy = run.strategy
        goal.active_joint = run.active_joint
        goal.radius_estimate = float(run.radius_estimate)
        sending = ev.in_executor(lambda: ev.action.send_goal_async(goal))

        def accepted() -> Any:
            sent = sending.result() if sending.done() else None
            return sent is not None and sent.done() and sent.result()

        handle = _wait(accepted, 10.0, "goal acceptance", alive)
        if not handle.accepted:
            raise DemoError(f"the supervisor rejected the goal of run '{run.name}'")
        asking = ev.in_executor(handle.get_result_async)

        def answered() -> Any:
            result_future = asking.result() if asking.done() else None
            return result_future is not None and result_future.done() and result_future.result()

        def watching() -> None:
            alive()
            if progress is not None:
                with ev._lock:
                    stage = ev.record.stage_changes[-1][1] if ev.record.stage_changes else ""
                angle = ev.door_angle()
                progress.update(stage, math.degrees(angle) if angle is not None else math.nan)

        wrapped = _wait(
            answered,
            result_timeout,
            f"the result of run '{run.name}'",
            watching,
        )
        result = wrapped.result
        time.sleep(0.5)  # the last /sim/door samples
        if snapshot is not None and ev.snapshot.wait_for_service(timeout_sec=5.0):
            from mrr_msgs.srv import Snapshot

            req = Snapshot.Request(path=str(snapshot.resolve()), width=960, height=720)
            shot = ev.snapshot.call_async(req)
            _wait(shot.done, 30.0, "the snapshot", alive)
        angle = ev.door_angle()
        with ev._lock:
            record = RunRecord(
                list(ev.record.door),
                [],
                list(ev.record.stage_changes),
                list(ev.record.mode_changes),
            )
    finally:
        if evaluator is not None:
            evaluator.close()
        codes = graph.stop()
        if log is None:
            sink.close()
    record.commands, record.efforts, record.joint_names = read_bag_series(bag_dir)
    figures = evaluate(record, run.pull_force)
    door_deg = math.degrees(angle) if angle is not None else float("nan")
    reached = door_deg >= run.target_deg - ANGLE_TOLERANCE_DEG
    entry: dict[str, Any] = {
        "name": run.name,
        "strategy": run.strategy,
        "door_radius_m": run.door.knob_radius,
        "pivot_friction_nm": run.door.friction_moment,
        "target_deg": run.target_deg,
        "door_angle_deg": round(door_deg, 2),
        "success": bool(result.success and reached),
        "duration_s": round(float(result.duration), 2),
        "bag": str(bag_dir),
        "pull_force_n": run.pull_force,
        "mean_commanded_force_n": _round(figures.get("mean_commanded_force_n")),
        "mean_knob_force_along_pull_n": _round(figures["mean_knob_force_along_pull_n"]),
        "peak_internal_force_n": _round(figures["peak_internal_force_n"]),
        "internal_force_p95_n": _round(figures.get("internal_force_p95_n")),
        "control_rate_hz": round(float(result.control_rate_hz), 1),
        "late_cycles": int(result.late_cycles),
        "cycles": int(result.cycles),
        "latency_p50_ms": round(float(result.latency_p50_ms), 3),
        "latency_p99_ms": round(float(result.latency_p99_ms), 3),
        "estimated_angle_deg": round(math.degrees(result.angle_reached), 2),
        "message": result.message,
        "failed_module": result.failed_module,
        "waist_start_deg": run.door.waist_start_deg,
        "radius_estimate_m": run.radius_estimate,
        "steady_samples": figures["steady_samples"],
        "wall_time_s": round(time.monotonic() - started, 1),
        "exit_codes": codes,
        # the task's stages as the action feedback reported them: (sim time s, stage)
        "stage_changes": [[round(t, 3), stage] for t, stage in record.stage_changes],
    }
    for key in ("along_pull_error_pct", "internal_force_pct"):
        if key in figures:
            entry[key] = _round(figures[key])
    for key in ("torque_fluctuation_nm", "torque_peak_nm", "torque_std_nm"):
        if key in figures:
            entry[key] = {k: _round(v) for k, v in figures[key].items()}
    return entry


def _round(value: float, digits: int = 3) -> float | None:
    return None if value is None or not math.isfinite(value) else round(float(value), digits)


# ------------------------------------------------------------------------------ the demo
#: The fields of a run in summary.json, in the issue's order.
SUMMARY_FIELDS = (
    "strategy",
    "door_radius_m",
    "pivot_friction_nm",
    "target_deg",
    "door_angle_deg",
    "success",
    "duration_s",
    "bag",
    "pull_force_n",
    "mean_commanded_force_n",
    "mean_knob_force_along_pull_n",
    "peak_internal_force_n",
    "internal_force_p95_n",
    "control_rate_hz",
    "late_cycles",
    "latency_p50_ms",
    "latency_p99_ms",
)

DEMO_RUNS = (
    RunSpec("force", "force"),
    RunSpec("multimode", "multimode"),
)


def default_graph() -> Path:
    """The installed default graph file."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("mrr_bringup")) / "config" / "graph.yaml"


def graph_assembly(graph_file: Path) -> str:
    """The arm assembly a graph file runs (its sim's ``assembly`` parameter)."""
    return str(_sim_param(graph_file, "assembly", "thesis_arm"))


def default_output(root: Path, graph_file: Path | None) -> Path:
    """Where ``./mrr demo`` writes without ``-o``.

    ``results/demo`` for the default graph, ``results/demo_<assembly>`` for a graph given
    with ``--config``, so one arm's demo never overwrites another's.
    """
    if graph_file is None:
        return root / "results" / "demo"
    return root / "results" / f"demo_{graph_assembly(graph_file)}"


def run_provenance(graph_file: Path) -> dict[str, Any]:
    """What summary.json records about the run: assembly, graph file, git commit."""
    import subprocess

    root = Path(os.environ.get("MRR_ROOT", Path(__file__).resolve().parents[3]))
    try:
        git = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True, text=True, timeout=10, check=False,
        )  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=10, check=False,
        )  # fmt: skip
        commit = git.stdout.strip() if git.returncode == 0 else None
        modified = bool(dirty.stdout.strip()) if dirty.returncode == 0 else None
    except (OSError, subprocess.TimeoutExpired):
        commit, modified = None, None
    return {
        "assembly": graph_assembly(graph_file),
        "graph": str(Path(graph_file).resolve()),
        "git_commit": commit,
        "git_modified": modified,
    }


def _bag_file(bag_dir: Path) -> str:
    files = sorted(bag_dir.glob("*.mcap"))
    return str(files[0]) if files else str(bag_dir)


def run_demo(
    out_dir: Path,
    graph_file: Path | None = None,
    runs: Sequence[RunSpec] = DEMO_RUNS,
    report: bool = True,
    echo: Callable[[str], None] = print,
    *,
    stream: IO[str] | None = None,
) -> int:
    """``./mrr demo``: every run of ``runs``, then summary.json, plots, snapshot, a summary.

    Each run's progress (stage changes, door angle) goes to ``stream`` (default stdout): a
    progress bar on a terminal, plain lines otherwise.

    Returns:
        0 when every run reached its target, else 1.
    """
    graph_file = graph_file or default_graph()
    out_dir.mkdir(parents=True, exist_ok=True)
    for run in runs:
        stale = out_dir / run.name
        if stale.exists():
            import shutil

            shutil.rmtree(stale)
    entries = []
    provenance = run_provenance(graph_file)  # the code as it was when the runs began
    start = time.monotonic()
    for index, run in enumerate(runs):
        echo(
            f"[demo] run {index + 1}/{len(runs)}: {run.strategy} on r = {run.door.knob_radius} m, "
            f"M_f = {run.door.friction_moment} N·m, {run.pull_force:g} N to {run.target_deg:g} deg"
        )
        shot = out_dir / "snapshot.png" if index == 0 else None
        progress = DoorProgress(run.target_deg, label=f"[demo] {run.name} ", stream=stream)
        try:
            entry = run_case(
                run, out_dir, graph_file, index=index, snapshot=shot, progress=progress
            )
        except DemoError as exc:
            progress.close()
            echo(f"[demo] run '{run.name}' failed: {exc}")
            entry = {"name": run.name, "strategy": run.strategy, "success": False,
                     "message": str(exc), "bag": str(out_dir / run.name)}  # fmt: skip
        progress.close()
        entry["bag"] = _bag_file(Path(entry["bag"]))
        _add_frames(Path(entry["bag"]), echo)
        entries.append(entry)
        echo(f"[demo]   {_one_line(entry)}")
    summary = {
        **provenance,
        "runs": [{k: e.get(k) for k in SUMMARY_FIELDS} for e in entries],
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out_dir / "details.json").write_text(json.dumps({"runs": entries}, indent=2) + "\n")
    if report:
        _reports(entries, out_dir, echo)
    ok = all(e.get("success") for e in entries)
    echo(
        f"[demo] {'PASS' if ok else 'FAIL'}: {sum(bool(e.get('success')) for e in entries)}/"
        f"{len(entries)} runs reached the target in {time.monotonic() - start:.0f} s; "
        f"results in {out_dir}"
    )
    return 0 if ok else 1


def _add_frames(bag: Path, echo: Callable[[str], None]) -> None:
    """The link transforms into the run's bag (mrr_bringup.bag_frames), for Foxglove."""
    from mrr_bringup.bag_frames import add_frames_to_bag
    from mrr_bringup.recorder import BagError

    bag_dir = bag.parent if bag.suffix == ".mcap" else bag
    if not bag_dir.is_dir():
        return
    try:
        done = add_frames_to_bag(bag_dir)
    except BagError as exc:
        echo(f"[demo]   no transforms in {bag_dir.name}: {exc}")
        return
    for d in done:
        echo(f"[demo]   {d.path.name}: {d.skipped or f'{d.moving} transform messages added'}")


def _reports(entries: Sequence[dict[str, Any]], out_dir: Path, echo: Callable[[str], None]):
    try:
        from mrr_bringup import report
    except ImportError:
        echo("[demo] no report module (mrr_bringup.report); plots skipped")
        return
    for e in entries:
        bag = Path(e["bag"])
        bag_dir = bag.parent if bag.suffix == ".mcap" else bag
        if not bag_dir.is_dir():
            continue
        try:
            plots = report.build_report(bag_dir, out_dir / f"report_{e['name']}", progress=False)
            echo(f"[demo]   report_{e['name']}/: {len(plots)} plots")
        except Exception as exc:
            echo(f"[demo]   no report for {e['name']}: {type(exc).__name__}: {exc}")


def _one_line(e: dict[str, Any]) -> str:
    if "door_angle_deg" not in e:
        return f"{e['strategy']}: FAILED: {e.get('message', '')}"
    verdict = "reached" if e["success"] else "did NOT reach"
    return (
        f"{e['strategy']}: door {e['door_angle_deg']} deg ({verdict} {e['target_deg']} deg) in "
        f"{e['duration_s']} s; knob force along the pull {e['mean_knob_force_along_pull_n']} N "
        + (
            f"(commanded {e['mean_commanded_force_n']} N of at most {e['pull_force_n']} N), "
            if e.get("mean_commanded_force_n") is not None
            else "(no force commanded), "
        )
        + f"internal peak/p95 {e['peak_internal_force_n']}/{e.get('internal_force_p95_n')} N; "
        f"{e['control_rate_hz']} Hz, {e['late_cycles']} late cycles, latency p50/p99 "
        f"{e['latency_p50_ms']}/{e['latency_p99_ms']} ms"
        + ("" if e["success"] else f"; {e.get('message', '')}")
    )


def spec_dict(run: RunSpec) -> dict[str, Any]:
    """A run spec as plain data (for JSON)."""
    return asdict(run)
