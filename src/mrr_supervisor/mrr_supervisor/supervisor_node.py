"""The supervisor node ``/mrr/supervisor``: the door task and the force law over the module nodes.

Thin wiring around :class:`mrr_supervisor.door_task.DoorTask` (stages, strategies, the force law
tau = J_b^T F_b + g(q) - D q_dot of (5.4)/(5.5), aborts). One control cycle at ``control_rate``
(250 Hz) reads the latest module states, calls ``DoorTask.step`` once and sends what it returns.

Interfaces (names with the default namespace ``/mrr``):

- in: ``<driver>/state`` (mrr_msgs/ModuleState) of every joint driven by one module, and
  ``/mrr/wrist/state`` (mrr_msgs/WristState) for the jointly driven DAUJ joints; the joint ->
  node mapping comes from the robot description (:mod:`mrr_supervisor.endpoints`);
- out: ``<driver>/command`` (mrr_msgs/ModuleCommand), ``/mrr/wrist/command``
  (mrr_msgs/WristCommand), ``/joint_states`` (sensor_msgs/JointState of every arm joint, effort =
  measured torque) every cycle, ``~/wrench_command`` (geometry_msgs/WrenchStamped in ``tool``,
  the wrench the arm is commanded to apply to the knob) every cycle of a task,
  ``~/door_estimate`` (mrr_msgs/DoorState: the task's door-angle estimate from the tool pose,
  its rate, and the knob wrench estimated from the torque sensors, in ``tool``) with each
  action feedback, latched (the last task's stays readable), ``~/stage`` (std_msgs/String,
  latched) when the task's stage changes, and ``/diagnostics`` at 1 Hz;
- action server ``open_door`` (mrr_msgs/action/OpenDoor), one goal at a time;
- clients: ``<node>/set_mode`` (mode changes, asynchronous, one in flight per node),
  ``/sim/grasp`` and ``/sim/release`` (std_srvs/Trigger, standing in for the gripper), and the
  publisher ``/sim/cart_velocity`` (geometry_msgs/Twist in ``mrr_base`` axes, standing in for
  the mobile base's drive; :mod:`mrr_supervisor.cart_motion`).

It never subscribes to anything under ``/sim/``: the door's radius, pivot and angle are never
seen; the task estimates the angle from the tool pose alone.

Nothing blocks: every service call is ``call_async`` with a done-callback, the action's execute
coroutine awaits a future that the control cycle completes. Commands to a node are held back
between a mode request and the first state that shows the new mode, so a setpoint is never
interpreted in the wrong mode (a TORQUE setpoint in N·m read as a position in rad).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist, WrenchStamped
from mrr_protocol.codec import Mode
from mrr_ros_common.command_topic import CommandTopic
from mrr_ros_common.cycle_inputs import CycleInputs, received_monotonic
from mrr_ros_common.executors import ignore_shutdown_race, make_executor, quiet_shutdown, spin
from mrr_ros_common.handoff import DeferredPublisher, HandOff
from mrr_ros_common.inbox import LoopInbox, LoopNotRunning
from nav_msgs.msg import Odometry
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.task import Future
from rclpy.time import Time
from rclpy.timer import Timer
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from mrr_msgs.action import OpenDoor
from mrr_msgs.msg import DoorState, ModuleCommand, ModuleState, WristCommand, WristState
from mrr_msgs.srv import SetMode
from mrr_ros_common import (
    DIAGNOSTICS_QOS,
    LATCHED_RELIABLE,
    LATEST_BEST_EFFORT,
    LATEST_RELIABLE,
    QUEUED_RELIABLE,
)
from mrr_ros_common import descriptor as _descriptor
from mrr_supervisor.cart_motion import CartMotion
from mrr_supervisor.cycle_stats import CycleMonitor
from mrr_supervisor.door_task import (
    CartMoveRequest,
    DoorGoal,
    DoorTask,
    DoorTaskConfig,
    GraspRequest,
    JointCommand,
    JointReading,
    ModeRequest,
    ReleaseRequest,
    Strategy,
    TaskOutput,
    TaskResult,
)
from mrr_supervisor.endpoints import Endpoint, EndpointKind, build_endpoints, joint_endpoint_map
from mrr_supervisor.exceptions import ConfigError, SupervisorError
from mrr_supervisor.model import ArmModel

#: Module and wrist states: best effort, newest only (matches any publisher).
STATE_QOS = LATEST_BEST_EFFORT
#: Commands to the joint drivers: best effort, newest only (their subscription is best effort).
MODULE_COMMAND_QOS = LATEST_BEST_EFFORT
#: Commands to the wrist node: reliable, since its subscription is reliable.
WRIST_COMMAND_QOS = QUEUED_RELIABLE
#: /joint_states and the wrench command: reliable keep-last(1), so every subscriber matches.
OUTPUT_QOS = LATEST_RELIABLE
#: The door estimate: published during a task only, so latched: the last task's estimate stays
#: readable afterwards (`./mrr echo /mrr/supervisor/door_estimate`, `ros2 topic echo`).
ESTIMATE_QOS = LATCHED_RELIABLE
#: The task's stage, on change only: latched, so a late viewer or recorder gets the current one.
STAGE_QOS = LATCHED_RELIABLE
#: Cart drive: best effort, newest only (the sim's subscription is best effort).
CART_QOS = LATEST_BEST_EFFORT
#: The base's odometry: the latest is what counts.
ODOMETRY_QOS = LATEST_BEST_EFFORT

STATUS_MODULE_LOST = ModuleState.STATUS_MODULE_LOST
#: Keep stepping a finished task this long so its final mode changes (hold) complete, s.
SETTLE_AFTER_RESULT = 2.0
#: After the cart stops, wait this long before pulling again (the passive arm settles), s.
CART_SETTLE_TIME = 0.3
#: Odometry older than this (s, by its arrival) is not used to measure a cart turn.
ODOMETRY_MAX_AGE = 0.5
#: The base is at rest when its odometry's speeds are below these, m/s and rad/s.
CART_REST_SPEED = 1e-3
CART_REST_YAW_RATE = 1e-3
#: A base whose odometry still moves this long after its move's end fails the move, s.
CART_STOP_TIMEOUT = 3.0


def pose_matrix(
    position: tuple[float, float, float], quaternion_xyzw: tuple[float, float, float, float]
) -> np.ndarray:
    """4x4 homogeneous matrix from a position (m) and a unit quaternion (x, y, z, w).

    Raises:
        ConfigError: the quaternion is (numerically) zero or not finite.
    """
    x, y, z, w = (float(v) for v in quaternion_xyzw)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(n) or n < 1e-9:
        raise ConfigError(f"knob_pose orientation is not a valid quaternion: {quaternion_xyzw}")
    x, y, z, w = x / n, y / n, z / n, w / n
    g = np.eye(4)
    g[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    g[:3, 3] = [float(v) for v in position]
    if not np.all(np.isfinite(g)):
        raise ConfigError(f"knob_pose position is not finite: {position}")
    return g


def door_goal_from_msg(goal: OpenDoor.Goal, base_frame: str) -> DoorGoal:
    """The core's goal from an ``OpenDoor`` goal message.

    Raises:
        ConfigError: unknown strategy, a knob pose in another frame, or a bad pose.
    """
    frame = goal.knob_pose.header.frame_id
    if frame not in ("", base_frame):
        raise ConfigError(
            f"knob_pose must be given in '{base_frame}' (got '{frame}'); the supervisor has "
            "no transform tree"
        )
    try:
        strategy = Strategy(goal.strategy or Strategy.FORCE.value)
    except ValueError:
        raise ConfigError(
            f"unknown strategy '{goal.strategy}'; one of {', '.join(s.value for s in Strategy)}"
        ) from None
    p, q = goal.knob_pose.pose.position, goal.knob_pose.pose.orientation
    return DoorGoal(
        knob_pose=pose_matrix((p.x, p.y, p.z), (q.x, q.y, q.z, q.w)),
        pull_force=float(goal.pull_force),
        target_angle=float(goal.target_angle),
        strategy=strategy,
        active_joint=str(goal.active_joint),
        radius_estimate=float(goal.radius_estimate),
    )


def _time_msg(seconds: float) -> TimeMsg:
    """A time of the node's clock (s, as the cycle holds it) as a message stamp."""
    return Time(nanoseconds=round(seconds * 1e9)).to_msg()


@dataclass(frozen=True)
class EndpointPort:
    """A joint endpoint in the same process, for the arm controller.

    ``command.publish_values(setpoint, feedforward)`` takes a module's values, or lists of the
    wrist's joints' values; ``set_mode`` is a client
    (``service_is_ready``, ``call_async``) answered within the call.
    """

    command: Any
    set_mode: Any


@dataclass
class _EndpointState:
    """What the node knows about one endpoint between cycles."""

    endpoint: Endpoint
    readings: dict[str, JointReading] = field(default_factory=dict)
    received_mono: float | None = None  # time.monotonic() of the latest state
    modules_faulted: str = ""  # for the wrist: the faulted motor's module name
    mode_in_flight: Mode | None = None  # a set_mode call is running for this mode
    mode_next: Mode | None = None  # requested while another call was in flight
    mode_waiters: list[str] = field(default_factory=list)  # joints told when it answers
    await_mode: Mode | None = None  # hold commands until a state shows this mode


@dataclass
class _ActiveGoal:
    """The goal being executed."""

    handle: ServerGoalHandle
    task: DoorTask
    done: Future
    result: TaskResult | None = None
    result_at: float | None = None
    cart: CartMotion | None = None
    cart_stopped_at: float | None = None
    cart_start_yaw: float | None = None  # the base's odometry yaw when the move began, rad
    last_feedback: float = -math.inf
    last_feedback_key: tuple | None = None  # (stage, joint modes) of the last feedback sent
    last_estimate: tuple[float, float] | None = None  # (time, angle) of the last door_estimate
    cancel_seen: bool = False


class SupervisorNode(Node):
    """ROS wiring of the door task (see the module docstring)."""

    def __init__(
        self,
        *,
        ports: dict[str, EndpointPort] | None = None,
        handoff: HandOff | None = None,
        inbox: LoopInbox | None = None,
        **kwargs: object,
    ) -> None:
        """Create the node; ``kwargs`` go to :class:`rclpy.node.Node` (e.g. ``context``).

        Standalone (``ports`` None) it reads and commands the joints over their topics and
        services and runs its own cycle timer. Hosted by the arm controller, ``ports`` maps each
        endpoint's node (``/mrr/<module>``, ``/mrr/wrist``) to its driver in the same process:
        the controller calls :meth:`run_cycle` with the states on its loop, and ``handoff``
        publishes what the cycle publishes.
        """
        kwargs.setdefault("namespace", "/mrr")
        super().__init__("supervisor", **kwargs)
        p = self.declare_parameter
        assembly = p(
            "assembly", "thesis_arm", _descriptor("mrr_description assembly", read_only=True)
        ).value
        description = p(
            "robot_description",
            "",
            _descriptor("URDF text; '' = generate it from the assembly", read_only=True),
        ).value
        self.rate = float(
            p(
                "control_rate",
                250.0,
                _descriptor("control cycle rate, Hz", read_only=True, float_range=(1.0, 1000.0)),
            ).value
        )
        driver_ns = p(
            "driver_namespace",
            "/mrr",
            _descriptor("namespace of the joint drivers", read_only=True),
        ).value
        wrist_node = p(
            "wrist_node",
            "/mrr/wrist",
            _descriptor("node serving the jointly driven (DAUJ) joints", read_only=True),
        ).value
        grasp_srv = p("grasp_service", "/sim/grasp", _descriptor("gripper close (Trigger)")).value
        release_srv = p(
            "release_service", "/sim/release", _descriptor("gripper open (Trigger)")
        ).value
        cart_topic = p(
            "cart_velocity_topic",
            "/sim/cart_velocity",
            _descriptor("mobile base velocity command (Twist in mrr_base axes)"),
        ).value
        odometry_topic = p(
            "cart_odometry_topic",
            "/odom",
            _descriptor(
                "the mobile base's odometry (nav_msgs/Odometry): a repositioning counts the "
                "turn it measures, not the one commanded; empty: the commanded turn"
            ),
        ).value
        self.cart_yaw_rate = float(
            p(
                "cart_yaw_rate",
                0.2,
                _descriptor("turn rate of the cart in repositioning, rad/s", float_range=(0.01, 2)),
            ).value
        )
        self.cart_acceleration = float(
            p(
                "cart_acceleration",
                0.25,
                _descriptor(
                    "the cart's speed ramps in repositioning, m/s² (0: velocity steps)",
                    float_range=(0.0, 5.0),
                ),
            ).value
        )
        self.cart_yaw_acceleration = float(
            p(
                "cart_yaw_acceleration",
                0.5,
                _descriptor(
                    "the cart's turn-rate ramps in repositioning, rad/s² (0: steps)",
                    float_range=(0.0, 10.0),
                ),
            ).value
        )
        self.feedback_period = 1.0 / float(
            p(
                "feedback_rate",
                10.0,
                _descriptor(
                    "action feedback rate, Hz; a stage or joint mode change is sent at once",
                    float_range=(0.1, 250.0),
                ),
            ).value
        )
        self.max_cycle_gap = float(
            p(
                "max_cycle_gap",
                0.05,
                _descriptor(
                    "a cycle that starts this long after the last one (a hang, a stall) stops "
                    "the task: it holds and aborts the goal with the cause, before it acts on "
                    "anything, s (default: the modules' watchdog, 50 ms)",
                    float_range=(0.005, 10.0),
                ),
            ).value
        )
        #: the pace time at which the last cycle began (see max_cycle_gap), s
        self._last_pace: float | None = None
        self.task_config = self._declare_task_config()

        urdf, joint_modules = self._description(str(assembly), str(description))
        self.model = ArmModel(urdf)
        self.endpoints = build_endpoints(
            self.model.joint_names,
            joint_modules,
            namespace=str(driver_ns),
            group_node=str(wrist_node),
        )
        self._joint_map = joint_endpoint_map(self.endpoints)
        self._ep: dict[str, _EndpointState] = {e.node: _EndpointState(e) for e in self.endpoints}

        #: the callbacks' way into the cycle's state (:mod:`mrr_ros_common.inbox`): hosted, the
        #: arm controller's queue, drained by its loop at the top of a cycle; standalone the
        #: node's own, whose lock the cycle timer and the callbacks share
        self.inbox = LoopInbox(self.get_fully_qualified_name()) if inbox is None else inbox
        #: the time of the hosted cycle in progress (run_cycle), s; None outside it
        self._cycle_now: float | None = None
        self._hosted = ports is not None
        self._active: _ActiveGoal | None = None
        self.monitor = CycleMonitor(1.0 / self.rate)
        self._lifetime = CycleMonitor(1.0 / self.rate)
        self._last_summary: dict[str, float | int] = {}

        self._control_group = MutuallyExclusiveCallbackGroup()
        self._client_group = ReentrantCallbackGroup()
        self._action_group = ReentrantCallbackGroup()
        self._module_pubs: dict[str, Any] = {}
        self._mode_clients: dict[str, Any] = {}
        # The joints' states are taken at the start of each control cycle, not dispatched by
        # the executor: six 250 Hz topics woke it 1,500 times a second.
        self._inputs = CycleInputs(self)
        #: the base's yaw from its odometry, rad, when it arrived (time.monotonic()), and
        #: whether its twist said it was at rest
        self._odometry: tuple[float, float, bool] | None = None
        if odometry_topic:
            self._inputs.subscribe(
                Odometry, odometry_topic, self._on_odometry, ODOMETRY_QOS, with_info=True
            )
        #: endpoint node -> callback(state, info) taking its state (the arm controller's feed)
        self.state_sinks: dict[str, Callable[..., None]] = {}
        for e in self.endpoints:
            self.state_sinks[e.node] = (
                self._module_state_callback(e)
                if e.kind is EndpointKind.MODULE
                else self._wrist_state_callback(e)
            )
            if ports is not None:
                port = ports[e.node]
                self._module_pubs[e.node] = port.command
                self._mode_clients[e.node] = port.set_mode
                continue
            if e.kind is EndpointKind.MODULE:
                self._module_pubs[e.node] = CommandTopic(
                    self,
                    self.create_publisher(ModuleCommand, e.topic("command"), MODULE_COMMAND_QOS),
                    ModuleCommand,
                )
                self._inputs.subscribe(
                    ModuleState,
                    e.topic("state"),
                    self._module_state_callback(e),
                    STATE_QOS,
                    with_info=True,
                )
            else:
                self._module_pubs[e.node] = CommandTopic(
                    self,
                    self.create_publisher(WristCommand, e.topic("command"), WRIST_COMMAND_QOS),
                    WristCommand,
                )
                self._inputs.subscribe(
                    WristState,
                    e.topic("state"),
                    self._wrist_state_callback(e),
                    STATE_QOS,
                    with_info=True,
                )
            self._mode_clients[e.node] = self.create_client(
                SetMode, e.topic("set_mode"), callback_group=self._client_group
            )
        self._grasp_client = self.create_client(
            Trigger, grasp_srv, callback_group=self._client_group
        )
        self._release_client = self.create_client(
            Trigger, release_srv, callback_group=self._client_group
        )

        def publisher(msg_type: Any, topic: str, qos: Any) -> Any:
            created = self.create_publisher(msg_type, topic, qos)
            return created if handoff is None else DeferredPublisher(created, handoff)

        self._cart_pub = publisher(Twist, cart_topic, CART_QOS)
        self._joint_pub = publisher(JointState, "/joint_states", OUTPUT_QOS)
        self._wrench_pub = publisher(WrenchStamped, "~/wrench_command", OUTPUT_QOS)
        self._estimate_pub = publisher(DoorState, "~/door_estimate", ESTIMATE_QOS)
        self._diag_pub = publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        self._stage_pub = publisher(String, "~/stage", STAGE_QOS)
        self._published_stage = ""
        self._action = ActionServer(
            self,
            OpenDoor,
            "open_door",
            execute_callback=self._execute,
            goal_callback=self._on_goal,
            cancel_callback=self._on_cancel,
            callback_group=self._action_group,
        )
        self._cycle_timer: Timer | None = None
        if ports is None:
            self._cycle_timer = self.create_timer(
                1.0 / self.rate, self._cycle, callback_group=self._control_group
            )
        # wakes the executor when the cycle, on another thread, ends a goal
        self._wake = self.create_guard_condition(lambda: None)
        self.create_timer(1.0, self._publish_diagnostics, callback_group=self._control_group)
        nodes = ", ".join(f"{e.node} ({'/'.join(e.joints)})" for e in self.endpoints)
        self.get_logger().info(
            f"supervisor for '{assembly}' at {self.rate:g} Hz; joints served by {nodes}"
        )

    # ------------------------------------------------------------------ parameters
    def _declare_task_config(self) -> DoorTaskConfig:
        d = DoorTaskConfig()
        p = self.declare_parameter

        def num(name: str, default: float, text: str, lo: float, hi: float) -> float:
            return float(
                p(f"task.{name}", float(default), _descriptor(text, float_range=(lo, hi))).value
            )

        def deg(name: str, default_rad: float, text: str, hi: float) -> float:
            return math.radians(num(f"{name}_deg", math.degrees(default_rad), text, 0.0, hi))

        damping_joints = p(
            "task.damping_joints",
            [""],
            _descriptor("joints with a damping gain of their own (with task.damping_values)"),
        ).value
        damping_values = p(
            "task.damping_values",
            [0.0],
            _descriptor("their damping, N·m·s/rad (others: M_ii / damping_time_constant)"),
        ).value
        damping = {
            str(j): float(v) for j, v in zip(damping_joints, damping_values, strict=False) if j
        }
        opening = int(
            p(
                "task.opening_sign",
                0,
                _descriptor(
                    "door opening sense about +z (+1/-1); 0 latches it from the motion",
                    int_range=(-1, 1),
                ),
            ).value
        )
        hinge = int(
            p(
                "task.hinge_side",
                d.hinge_side,
                _descriptor("position baseline only: hinge on the tool's +x (1) or -x (-1)"),
            ).value
        )
        return DoorTaskConfig(
            pre_grasp_standoff=num(
                "pre_grasp_standoff", d.pre_grasp_standoff, "pre-grasp standoff, m", 0.0, 0.5
            ),
            approach_speed_fraction=num(
                "approach_speed_fraction",
                d.approach_speed_fraction,
                "fraction of the velocity limits in the approach",
                0.01,
                1.0,
            ),
            grasp_tolerance=num(
                "grasp_tolerance", d.grasp_tolerance, "tool-to-knob distance to grasp, m", 1e-4, 0.1
            ),
            settle_timeout=num(
                "settle_timeout", d.settle_timeout, "approach settle time, s", 0.0, 60.0
            ),
            grasp_stiffness=num(
                "grasp_stiffness",
                d.grasp_stiffness,
                "compliant grasp: TORQUE with gravity + this joint stiffness about the grasp "
                "pose while the gripper closes, N·m/rad; 0: the grasp in POSITION",
                0.0,
                5000.0,
            ),
            grasp_damping=num(
                "grasp_damping", d.grasp_damping, "compliant grasp damping, N·m·s/rad", 0.0, 500.0
            ),
            grasp_settle_time=num(
                "grasp_settle_time",
                d.grasp_settle_time,
                "compliant grasp: time in TORQUE before the gripper closes, s",
                0.0,
                5.0,
            ),
            force_ramp_time=num(
                "force_ramp_time", d.force_ramp_time, "pull force ramp, s", 0.0, 10.0
            ),
            pull_speed=num(
                "pull_speed",
                d.pull_speed,
                "force strategy: 0 pulls with the goal's force; > 0 with the least force up "
                "to it that keeps the knob moving at this speed, m/s",
                0.0,
                0.5,
            ),
            pull_speed_ki=num(
                "pull_speed_ki", d.pull_speed_ki, "pull-speed regulator, N/(m/s)/s", 1e-3, 1e4
            ),
            pull_speed_kp=num(
                "pull_speed_kp", d.pull_speed_kp, "pull-speed regulator, N/(m/s)", 1e-3, 1e4
            ),
            damping=damping,
            damping_time_constant=num(
                "damping_time_constant",
                d.damping_time_constant,
                "default damping D_ii = M_ii / this, s",
                1e-3,
                100.0,
            ),
            torque_limit_fraction=num(
                "torque_limit_fraction",
                d.torque_limit_fraction,
                "fraction of each module's rated torque the force law may use",
                0.01,
                1.0,
            ),
            reposition_angle=deg(
                "reposition_angle", d.reposition_angle, "door angle between repositionings", 90.0
            ),
            limit_margin=deg(
                "limit_margin", d.limit_margin, "joint-limit margin that repositions early", 30.0
            ),
            reposition_min_remaining=deg(
                "reposition_min_remaining",
                d.reposition_min_remaining,
                "no repositioning this close to the target",
                90.0,
            ),
            multimode_joint_speed=num(
                "multimode_joint_speed",
                d.multimode_joint_speed,
                "speed of the multimode ACTIVE joint, rad/s",
                1e-3,
                1.0,
            ),
            position_door_rate=deg(
                "position_door_rate", d.position_door_rate, "baseline door rate, deg/s", 45.0
            ),
            hinge_side=hinge,
            opening_sign=opening if opening else None,
            cart_speed=num("cart_speed", d.cart_speed, "cart speed, m/s", 0.01, 1.0),
            stale_timeout=num(
                "stale_timeout", d.stale_timeout, "stale module state aborts, s", 0.005, 10.0
            ),
            mode_switch_timeout=num(
                "mode_switch_timeout", d.mode_switch_timeout, "mode change time, s", 0.05, 30.0
            ),
            service_timeout=num(
                "service_timeout", d.service_timeout, "grasp/release reply time, s", 0.1, 60.0
            ),
            cart_timeout=num("cart_timeout", d.cart_timeout, "cart move time, s", 1.0, 600.0),
            stall_timeout=num(
                "stall_timeout", d.stall_timeout, "no progress this long aborts, s", 1.0, 600.0
            ),
            adaptive_gain=num(
                "adaptive_gain",
                d.adaptive_gain,
                "adaptive strategy: tangent estimate's gain, s/m^2",
                1.0,
                1e6,
            ),
            adaptive_radial_gain=num(
                "adaptive_radial_gain",
                d.adaptive_radial_gain,
                "adaptive strategy: radial force loop's integral gain, 1/s",
                0.0,
                100.0,
            ),
            ceiling_time=num(
                "ceiling_time",
                d.ceiling_time,
                "force/adaptive: pulling at the goal's force this long without motion aborts, s",
                0.0,
                60.0,
            ),
            stall_angle=deg("stall_angle", d.stall_angle, "progress that counts", 10.0),
            max_duration=num("max_duration", d.max_duration, "task time limit, s", 1.0, 3600.0),
        )

    def _description(self, assembly: str, text: str) -> tuple[str, dict[str, tuple[str, ...]]]:
        """URDF text and joint -> CAN modules, from the one description source."""
        import mrr_description

        try:
            info = mrr_description.get_assembly(assembly)
        except mrr_description.DescriptionError as exc:
            raise ConfigError(f"robot description '{assembly}': {exc}") from exc
        urdf = text or info.urdf()
        return urdf, {j.name: tuple(j.can_modules) for j in info.joints}

    # ------------------------------------------------------------------ states in
    def _module_state_callback(self, e: Endpoint) -> Callable[[ModuleState], None]:
        joint = e.joints[0]

        def callback(msg: ModuleState, info: dict) -> None:
            self._store(
                e,
                {
                    joint: JointReading(
                        position=float(msg.position),
                        velocity=float(msg.velocity),
                        torque=float(msg.torque),
                        mode=self._mode(msg.mode),
                        stamp=self._now(),
                        fault_code=int(msg.fault_code),
                        fault_message=str(msg.fault_message),
                        module_lost=bool(msg.status & STATUS_MODULE_LOST),
                    )
                },
                str(msg.module) if msg.fault_code else "",
                info,
            )

        return callback

    def _wrist_state_callback(self, e: Endpoint) -> Callable[[WristState], None]:
        def callback(msg: WristState, info: dict) -> None:
            names = list(msg.joint_names) or list(e.joints)
            faulted = next((m.module for m in msg.motors if m.fault_code), "")
            now = self._now()
            mode = self._mode(msg.mode)
            state = self._ep[e.node]
            switching = state.mode_in_flight is not None or state.await_mode is not None
            if mode is Mode.FAULT and not msg.fault_code and switching:
                # The wrist switches its two motors one after the other and reports FAULT
                # ("motor modes disagree") in between; during our own mode change that is
                # the switch in progress, not a fault: the joints are in no mode yet.
                mode = Mode.OFF
            readings = {}
            for k, name in enumerate(names[:2]):
                if name not in e.joints:
                    continue
                readings[name] = JointReading(
                    position=float(msg.position[k]),
                    velocity=float(msg.velocity[k]),
                    torque=float(msg.torque[k]),
                    mode=mode,
                    stamp=now,
                    fault_code=int(msg.fault_code),
                    fault_message=str(msg.fault_message),
                    module_lost=bool(msg.status & STATUS_MODULE_LOST),
                )
            self._store(
                e, readings, faulted or (e.node.rsplit("/", 1)[-1] if msg.fault_code else ""), info
            )

        return callback

    @staticmethod
    def _mode(value: int) -> Mode:
        try:
            return Mode(int(value))
        except ValueError:
            return Mode.FAULT

    def _store(
        self, e: Endpoint, readings: dict[str, JointReading], faulted: str, info: dict
    ) -> None:
        state = self._ep[e.node]
        state.readings.update(readings)
        state.received_mono = received_monotonic(info)
        state.modules_faulted = faulted
        if (
            state.await_mode is not None
            and state.mode_in_flight is None
            and all(r.mode is state.await_mode for r in readings.values())
        ):
            state.await_mode = None

    def _now(self) -> float:
        if self._cycle_now is not None:
            return self._cycle_now  # one time for the whole of a hosted cycle
        return self.get_clock().now().nanoseconds * 1e-9

    # ------------------------------------------------------------------ the cycle
    def _cycle(self) -> None:
        # SIGINT may shut the context down between the wake and a publish
        with self.inbox.guard(), ignore_shutdown_race(self.context):
            self._control_cycle()

    def run_cycle(self, states: dict[str, Any]) -> None:
        """One control cycle on ``states`` (endpoint node -> its state message, just read).

        The arm controller's loop calls it; the states are ModuleState / WristState messages
        as the endpoints publish them.
        """
        with self.inbox.guard():
            self._cycle_now = self.get_clock().now().nanoseconds * 1e-9
            try:
                for node, msg in states.items():
                    sink = self.state_sinks.get(node)
                    if sink is not None:
                        sink(msg, {})
                self._cycle()
            finally:
                self._cycle_now = None

    def _control_cycle(self) -> None:
        start = time.monotonic()
        self._inputs.take()
        now = self._now()
        readings: dict[str, JointReading] = {}
        for state in self._ep.values():
            readings.update(state.readings)
        self._publish_joint_states(readings)
        # (under the inbox's guard: _cycle holds it)
        active = self._active
        # the cycle's pace: on the arm controller's loop its monotonic clock (sim time there is
        # an extrapolation of /clock, whose steps are no late cycles), else the node's clock
        pace = time.monotonic() if self._hosted else now
        gap = pace - self._last_pace if self._last_pace is not None else 0.0
        self._last_pace = pace
        if active is not None and gap > self.max_cycle_gap:
            # before anything else: the readings and the wrench of a cycle this late are stale
            active.task.abort(
                f"supervisor cycle {gap * 1e3:.0f} ms after the last one (bound "
                f"{self.max_cycle_gap * 1e3:.0f} ms): this process hung or stalled; stopped "
                "pulling and holding"
            )
        if active is None:
            self._lifetime.begin(pace)
            self._lifetime.record(None, time.monotonic() - start)
            return
        self.monitor.begin(pace)
        self._lifetime.begin(pace)
        if active.handle.is_cancel_requested and not active.cancel_seen:
            active.cancel_seen = True
            active.task.cancel("cancelled by the client: stopped pulling and holding")
        try:
            out = active.task.step(now, readings)
        except SupervisorError as exc:
            # A core error is a bug or a bad configuration; stop the task, keep the node.
            self.get_logger().error(f"door task error: {exc}")
            active.task.abort(f"internal error: {exc}")
            out = None
        latency = None
        if out is not None:
            self._dispatch(active, out, now)
            latency = self._send_commands(out)
            self._publish_wrench(out)
            # at the feedback rate, and at once when the stage or a joint's mode changes
            key = (out.feedback.stage, tuple(out.feedback.joint_modes))
            if (
                now - active.last_feedback >= self.feedback_period
                or key != active.last_feedback_key
            ):
                active.last_feedback = now
                active.last_feedback_key = key
                self._publish_feedback(active, out, now)
                if out.feedback.stage.value != self._published_stage:
                    self._published_stage = out.feedback.stage.value
                    self._stage_pub.publish(String(data=self._published_stage))
                self._publish_estimate(active, out, now)
        self._drive_cart(active, now)
        result = active.task.result
        if result is not None and active.result is None:
            active.result = result
            active.result_at = now
            self._stop_cart(active)
            self._last_summary = self.monitor.summary().as_dict()
            active.done.set_result(result)
            self._wake.trigger()  # the executor resumes _execute now, not at its next wake
        elapsed = time.monotonic() - start
        self.monitor.record(latency, elapsed)
        self._lifetime.record(latency, elapsed)
        if active.result_at is not None and (
            now - active.result_at > SETTLE_AFTER_RESULT or self._settled()
        ):
            self._active = None

    def _settled(self) -> bool:
        return all(s.mode_in_flight is None and s.await_mode is None for s in self._ep.values())

    def _dispatch(self, active: _ActiveGoal, out: TaskOutput, now: float) -> None:
        for request in out.requests:
            if isinstance(request, ModeRequest):
                self._request_mode(active, request)
            elif isinstance(request, GraspRequest):
                self._trigger(self._grasp_client, active, active.task.on_grasp_result)
            elif isinstance(request, ReleaseRequest):
                self._trigger(self._release_client, active, active.task.on_release_result)
            elif isinstance(request, CartMoveRequest):
                self._start_cart(active, request, now)

    # ------------------------------------------------------------------ mode changes
    def _request_mode(self, active: _ActiveGoal, request: ModeRequest) -> None:
        e, _ = self._joint_map[request.joint]
        state = self._ep[e.node]
        if state.mode_in_flight is not None:
            if state.mode_in_flight is request.mode:
                state.mode_waiters.append(request.joint)
            else:
                state.mode_next = request.mode
                state.mode_waiters.append(request.joint)
            return
        self._call_set_mode(active, state, request.mode, [request.joint])

    def _call_set_mode(
        self, active: _ActiveGoal, state: _EndpointState, mode: Mode, joints: list[str]
    ) -> None:
        client = self._mode_clients[state.endpoint.node]
        if not client.service_is_ready():
            for joint in joints:
                active.task.on_mode_result(
                    joint, False, f"service {client.srv_name} is not available"
                )
            return
        request = SetMode.Request()
        request.mode = int(mode)
        request.passive_strategy = ""
        request.motion_trend = 0
        state.mode_in_flight = mode
        state.mode_waiters = list(joints)
        state.await_mode = mode  # commands held until a state shows it
        future = client.call_async(request)
        future.add_done_callback(lambda f: self._on_mode_reply(active, state, mode, f))

    def _on_mode_reply(
        self, active: _ActiveGoal, state: _EndpointState, mode: Mode, future: Future
    ) -> None:
        # in-process (hosted) the reply comes within the call, on the loop: it runs at once
        self._on_loop(self._mode_reply, active, state, mode, future)

    def _on_loop(self, fn: Callable[..., None], *args: Any) -> None:
        """``fn(*args)`` on the cycle's thread (or under its lock), from a callback."""
        try:
            self.inbox.call(fn, *args)
        except LoopNotRunning as exc:
            self.get_logger().error(str(exc), throttle_duration_sec=5.0)

    def _mode_reply(
        self, active: _ActiveGoal, state: _EndpointState, mode: Mode, future: Future
    ) -> None:
        if future.cancelled() or future.exception() is not None:
            ok, message = False, f"set_mode call failed: {future.exception()}"
        else:
            response = future.result()
            ok, message = bool(response.success), str(response.message)
        waiters = state.mode_waiters
        state.mode_waiters = []
        state.mode_in_flight = None
        if not ok:
            state.await_mode = None
            self.get_logger().warning(f"{state.endpoint.node} refused {mode.name}: {message}")
        elif all(r.mode is mode for r in state.readings.values()):
            state.await_mode = None
        for joint in dict.fromkeys(waiters):
            active.task.on_mode_result(joint, ok, message)
        following = state.mode_next
        state.mode_next = None
        if following is not None and following is not mode and self._active is active:
            self._call_set_mode(active, state, following, list(state.endpoint.joints))

    # ------------------------------------------------------------------ gripper and cart
    def _trigger(
        self,
        client: rclpy.client.Client,
        active: _ActiveGoal,
        on_result: Callable[[bool, str], None],
    ) -> None:
        if not client.service_is_ready():
            on_result(False, f"service {client.srv_name} is not available")
            return
        future = client.call_async(Trigger.Request())

        def done(f: Future) -> None:
            if f.cancelled() or f.exception() is not None:
                on_result(False, f"{client.srv_name} call failed: {f.exception()}")
            else:
                on_result(bool(f.result().success), str(f.result().message))

        # the gripper's services are the sim's: the answer comes on the executor's thread
        future.add_done_callback(lambda f: self._on_loop(done, f))

    def _on_odometry(self, msg: Odometry, info: dict) -> None:
        q = msg.pose.pose.orientation
        yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        v = msg.twist.twist
        rest = (
            math.hypot(v.linear.x, v.linear.y) < CART_REST_SPEED
            and abs(v.angular.z) < CART_REST_YAW_RATE
        )
        self._odometry = (yaw, received_monotonic(info), rest)

    def _fresh_odometry(self) -> tuple[float, float, bool] | None:
        odometry = self._odometry
        if odometry is None or time.monotonic() - odometry[1] > ODOMETRY_MAX_AGE:
            return None
        return odometry

    def _odometry_yaw(self) -> float | None:
        """The base's yaw from odometry received within ODOMETRY_MAX_AGE, else None."""
        odometry = self._fresh_odometry()
        return None if odometry is None else odometry[0]

    def _start_cart(self, active: _ActiveGoal, request: CartMoveRequest, now: float) -> None:
        try:
            active.cart = CartMotion(
                request.dx,
                request.dy,
                request.dyaw,
                request.speed,
                self.cart_yaw_rate,
                now,
                self.cart_acceleration,
                self.cart_yaw_acceleration,
            )
        except ConfigError as exc:
            active.task.on_cart_move_result(False, str(exc))
            return
        active.cart_stopped_at = None
        active.cart_start_yaw = self._odometry_yaw()
        self.get_logger().info(
            f"repositioning: cart by ({request.dx:.3f}, {request.dy:.3f}) m, "
            f"{math.degrees(request.dyaw):.1f} deg"
        )

    def _drive_cart(self, active: _ActiveGoal, now: float) -> None:
        motion = active.cart
        if motion is None:
            return
        v = motion.velocity(now)
        twist = Twist()
        twist.linear.x, twist.linear.y, twist.angular.z = v.vx, v.vy, v.wz
        self._cart_pub.publish(twist)
        if not motion.done(now):
            return
        odometry = self._fresh_odometry()
        if odometry is not None and not odometry[2]:
            # The base still moves by its odometry: its commands lag the profile (a stall of
            # the hand-off or of the base), and a turn counted now is short of the one it ends
            # with (in a sweep run the base turned 19.6 deg of a 12 deg move, 0.85 s after the
            # profile ended, and the estimate lost the difference). Wait for it to stop.
            active.cart_stopped_at = None
            if now - motion.start - motion.duration > CART_STOP_TIMEOUT:
                active.cart = None
                self._cart_pub.publish(Twist())
                active.task.on_cart_move_result(
                    False,
                    f"the cart still moved {CART_STOP_TIMEOUT:g} s after its move ended "
                    "(by its odometry)",
                )
            return
        if active.cart_stopped_at is None:
            active.cart_stopped_at = now
        elif now - active.cart_stopped_at >= CART_SETTLE_TIME:
            active.cart = None
            start, end = active.cart_start_yaw, self._odometry_yaw()
            turned = None
            if start is not None and end is not None:
                turned = math.remainder(end - start, math.tau)
                self.get_logger().info(
                    f"repositioned: the cart turned {math.degrees(turned):.2f} deg by its "
                    f"odometry ({math.degrees(motion.dyaw):.2f} deg commanded)"
                )
            else:
                self.get_logger().warning(
                    "repositioned without odometry: the door estimate counts the commanded "
                    f"turn, {math.degrees(motion.dyaw):.2f} deg",
                    throttle_duration_sec=10.0,
                )
            active.task.on_cart_move_result(True, motion.describe(), turned)

    def _stop_cart(self, active: _ActiveGoal) -> None:
        if active.cart is not None:
            active.cart = None
            self._cart_pub.publish(Twist())

    # ------------------------------------------------------------------ outputs
    def _send_commands(self, out: TaskOutput) -> float | None:
        """Publish every endpoint's command; returns the state-to-command latency, s."""
        oldest: float | None = None
        for e in self.endpoints:
            state = self._ep[e.node]
            if state.await_mode is not None or state.mode_in_flight is not None:
                continue
            commands = [out.commands.get(j) for j in e.joints]
            if any(c is None for c in commands):
                continue
            if e.kind is EndpointKind.MODULE:
                c: JointCommand = commands[0]
                self._module_pubs[e.node].publish_values(float(c.setpoint), float(c.feedforward))
            else:
                if len({c.mode for c in commands}) != 1:
                    continue  # the wrist has one mode; never send a mixed command
                self._module_pubs[e.node].publish_values(
                    [float(c.setpoint) for c in commands], [float(c.feedforward) for c in commands]
                )
            sent_mono = time.monotonic()
            if state.received_mono is not None:
                oldest = state.received_mono if oldest is None else min(oldest, state.received_mono)
        return None if oldest is None else sent_mono - oldest

    def _publish_joint_states(self, readings: dict[str, JointReading]) -> None:
        if not readings:
            return
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        names = [j for j in self.model.joint_names if j in readings]
        msg.name = names
        msg.position = [readings[j].position for j in names]
        msg.velocity = [readings[j].velocity for j in names]
        msg.effort = [readings[j].torque for j in names]
        self._joint_pub.publish(msg)

    def _publish_wrench(self, out: TaskOutput) -> None:
        msg = WrenchStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.model.tool_frame
        w = out.feedback.wrench_command
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(v) for v in w[:3])
        msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = (float(v) for v in w[3:])
        self._wrench_pub.publish(msg)

    def _publish_estimate(self, active: _ActiveGoal, out: TaskOutput, now: float) -> None:
        """The task's view of the door, beside the sim's truth (/sim/door) in a recording."""
        f = out.feedback
        msg = DoorState()
        msg.header.stamp = _time_msg(now)
        msg.header.frame_id = self.model.tool_frame
        msg.angle = float(f.door_angle)
        last = active.last_estimate
        if last is not None and now > last[0]:
            msg.velocity = (msg.angle - last[1]) / (now - last[0])
        active.last_estimate = (now, msg.angle)
        w = f.wrench_estimate
        wrench = msg.knob_wrench
        wrench.force.x, wrench.force.y, wrench.force.z = (float(v) for v in w[:3])
        wrench.torque.x, wrench.torque.y, wrench.torque.z = (float(v) for v in w[3:])
        self._estimate_pub.publish(msg)

    def _publish_feedback(self, active: _ActiveGoal, out: TaskOutput, now: float) -> None:
        f = out.feedback
        msg = OpenDoor.Feedback()
        # the cycle's time, so that a client can place a stage change without counting on
        # when the feedback reached it
        msg.stamp = _time_msg(now)
        msg.stage = f.stage.value
        msg.door_angle = float(f.door_angle)
        w = f.wrench_command
        msg.applied_wrench.force.x, msg.applied_wrench.force.y, msg.applied_wrench.force.z = (
            float(v) for v in w[:3]
        )
        msg.applied_wrench.torque.x, msg.applied_wrench.torque.y, msg.applied_wrench.torque.z = (
            float(v) for v in w[3:]
        )
        msg.joint_names = list(f.joint_names)
        msg.joint_modes = [int(m) for m in f.joint_modes]
        active.handle.publish_feedback(msg)

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus()

        def figures() -> tuple[dict[str, Any], str]:
            active = self._active
            stage = active.task.stage.value if active is not None else "idle"
            return self._lifetime.summary().as_dict(), stage

        try:
            s, stage = self.inbox.call(figures)
        except LoopNotRunning as exc:
            self.get_logger().error(str(exc), throttle_duration_sec=5.0)
            return
        status.level = DiagnosticStatus.OK
        status.name = "mrr/supervisor: control cycle"
        status.hardware_id = "supervisor"
        status.message = f"{stage}; {s['control_rate_hz']} Hz, {s['late_cycles']} late cycles"
        missing = [e.node for e in self.endpoints if self._ep[e.node].received_mono is None]
        if missing:
            status.level = DiagnosticStatus.WARN
            status.message += f"; no state yet from {', '.join(missing)}"
        status.values = [KeyValue(key=k, value=str(v)) for k, v in s.items()]
        status.values.append(KeyValue(key="stage", value=stage))
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        array.status = [status]
        self._diag_pub.publish(array)

    # ------------------------------------------------------------------ the action
    def _on_goal(self, goal: OpenDoor.Goal) -> GoalResponse:
        try:
            busy = self.inbox.call(self._task_running)
        except LoopNotRunning as exc:
            self.get_logger().error(f"open_door goal rejected: {exc}")
            return GoalResponse.REJECT
        if busy:
            self.get_logger().warning("open_door goal rejected: a door task is already running")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _task_running(self) -> bool:
        return self._active is not None and self._active.result is None

    def _on_cancel(self, goal_handle: ServerGoalHandle) -> CancelResponse:
        del goal_handle
        return CancelResponse.ACCEPT

    def _build_task(self, goal: OpenDoor.Goal) -> DoorTask:
        door_goal = door_goal_from_msg(goal, self.model.base_frame)
        if door_goal.strategy is Strategy.MULTIMODE and door_goal.active_joint:
            e, _ = self._joint_map.get(door_goal.active_joint, (None, 0))
            if e is not None and e.kind is EndpointKind.GROUP:
                module_kind = EndpointKind.MODULE
                single = [j for j, (x, _) in self._joint_map.items() if x.kind is module_kind]
                raise ConfigError(
                    f"active_joint '{door_goal.active_joint}' is a wrist joint; the wrist's two "
                    f"joints share one working mode; choose one of {', '.join(single)}"
                )
        return DoorTask(self.model, door_goal, self.task_config)

    async def _execute(self, goal_handle: ServerGoalHandle) -> OpenDoor.Result:
        result_msg = OpenDoor.Result()
        try:
            task = self._build_task(goal_handle.request)
        except SupervisorError as exc:
            result_msg.success = False
            result_msg.message = f"goal refused: {exc}"
            self.get_logger().error(result_msg.message)
            goal_handle.abort()
            return result_msg
        active = _ActiveGoal(goal_handle, task, Future())

        def begin() -> bool:
            # on the loop, at the top of a cycle: the task's first step is that cycle's
            if self._task_running():
                return False
            self.monitor.reset()
            self._active = active
            return True

        try:
            started = self.inbox.call(begin)
        except LoopNotRunning as exc:
            result_msg.message = f"goal refused: {exc}"
            goal_handle.abort()
            return result_msg
        if not started:
            result_msg.message = "goal refused: a door task is already running"
            goal_handle.abort()
            return result_msg
        g = task.goal
        self.get_logger().info(
            f"open_door: {g.strategy.value}, {g.pull_force:.1f} N, target "
            f"{math.degrees(g.target_angle):.1f} deg"
        )
        result: TaskResult = await active.done
        summary = self._last_summary
        result_msg.success = bool(result.success)
        result_msg.angle_reached = float(result.angle_reached)
        result_msg.duration = float(result.duration)
        result_msg.message = result.message
        result_msg.failed_module = self._module_name(result.failed_module)
        result_msg.control_rate_hz = float(summary.get("control_rate_hz", 0.0))
        result_msg.cycles = int(summary.get("cycles", 0))
        result_msg.late_cycles = int(summary.get("late_cycles", 0))
        result_msg.latency_p50_ms = float(summary.get("latency_p50_ms", 0.0))
        result_msg.latency_p99_ms = float(summary.get("latency_p99_ms", 0.0))
        log = self.get_logger().info if result.success else self.get_logger().error
        log(f"open_door {'succeeded' if result.success else 'failed'}: {result.message}")
        if result.success:
            goal_handle.succeed()
        elif active.cancel_seen:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result_msg

    def _module_name(self, joint: str) -> str:
        """The module behind a failed joint (the faulted wrist motor when known)."""
        if not joint:
            return ""
        entry = self._joint_map.get(joint)
        if entry is None:
            return joint
        e, _ = entry
        if e.kind is EndpointKind.MODULE:
            return e.modules[0]
        return self._ep[e.node].modules_faulted or e.node.rsplit("/", 1)[-1]

    def destroy_node(self) -> None:
        """Stop the cart if a task was moving it, then go."""
        with self.inbox.guard():
            if self._active is not None and self._active.cart is not None:
                self._cart_pub.publish(Twist())
        self._action.destroy()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Entry point ``supervisor``."""
    rclpy.init(args=args)
    node = None
    try:
        node = SupervisorNode()
        # One thread: every callback is short and the service calls are asynchronous, and on a
        # 2-core host the multi-threaded executor's per-callback overhead (thread pool, futures)
        # cost more CPU than the ~2000 state callbacks per second themselves.
        executor = make_executor()
        executor.add_node(node)
        with quiet_shutdown():
            spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SupervisorError as exc:
        rclpy.logging.get_logger("supervisor").fatal(str(exc))
        raise SystemExit(2) from None
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
