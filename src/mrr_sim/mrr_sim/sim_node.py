"""``sim``: the PyBullet sim of arm, cart and door, speaking CAN like the real modules.

Thin wiring around :class:`mrr_sim.pybullet_sim.ArmSim` (world + emulated firmware + bus).
The physics loop runs in its own thread at the fixed step (1 kHz), paced to real time by
``real_time_factor`` (0: as fast as possible); ROS callbacks only take the world's lock for
short operations. Topics and services (names absolute)::

    /clock               rosgraph_msgs/Clock      sim time at ``clock_rate`` (others: use_sim_time)
    /sim/door            mrr_msgs/DoorState       ground truth: angle, velocity, knob wrench
    /sim/cart_pose       geometry_msgs/PoseStamped  ground truth, frame "world"
    /odom                nav_msgs/Odometry        the mobile base's own odometry (not under
                         /sim/: a real base publishes it), pose in "odom" (where the cart
                         stood at start), twist in mrr_base axes; exact in the sim, as a real
                         base's wheel odometry over one short move nearly is
    /sim/joint_states    sensor_msgs/JointState   ground truth of every URDF joint
    /sim/cart_velocity   geometry_msgs/Twist (in) drive the cart, mrr_base axes; like a
                         mobile base's cmd_vel it stops the cart when no command came for
                         ``cart.command_timeout`` (sim time)
    /sim/grasp, /sim/release, /sim/reset          std_srvs/Trigger
    /sim/set_cart_pose   mrr_msgs/SetCartPose
    /sim/snapshot        mrr_msgs/Snapshot        PNG from PyBullet's CPU renderer

Run it with ``./mrr run mrr_sim sim`` (``ros2 run mrr_sim sim``) instead of ``module_sim``.
"""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path

import can
import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Twist
from mrr_protocol.can_io import enlarge_receive_buffer
from mrr_ros_common.control_process import CollectorClock, freeze_startup, set_switch_interval
from mrr_ros_common.cycle_inputs import CycleInputs
from mrr_ros_common.executors import ignore_shutdown_race, quiet_shutdown
from mrr_ros_common.realtime import describe_scheduling, make_realtime
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from mrr_msgs.msg import DoorState
from mrr_msgs.srv import SetCartPose, Snapshot
from mrr_ros_common import DIAGNOSTICS_QOS, LATEST_BEST_EFFORT, LATEST_RELIABLE
from mrr_ros_common import descriptor as _descriptor
from mrr_sim.door import DoorParams
from mrr_sim.module_firmware import AGE_BIN, format_histogram, merge_histograms, window_figures
from mrr_sim.pybullet_sim import ArmSim, Pacer
from mrr_sim.sim_errors import GraspError, SimConfigError, SimError
from mrr_sim.world import CartPose, World, WorldParams, png_bytes

#: /clock: reliable keep-last(1), so both reliable and best-effort subscribers match.
CLOCK_QOS = LATEST_RELIABLE
#: Ground-truth streams: latest value wins.
TRUTH_QOS = LATEST_BEST_EFFORT
#: Cart velocity commands: latest wins, best effort so any publisher matches.
COMMAND_QOS = LATEST_BEST_EFFORT
#: Longest a service waits for the physics loop to hand over the world, s.
LOCK_TIMEOUT = 2.0
#: A physics step (firmware, physics, publishing) this long is logged as a stall, s.
STEP_STALL = 0.015


def _stamp(seconds: float) -> Time:
    sec = math.floor(seconds)
    return Time(sec=int(sec), nanosec=round((seconds - sec) * 1e9) % 1_000_000_000)


class SimNode(Node):
    """ROS wiring of the PyBullet sim."""

    def __init__(self, **kwargs) -> None:
        super().__init__("sim", **kwargs)
        p = self.declare_parameter
        assembly = p(
            "assembly", "thesis_arm", _descriptor("mrr_description assembly", read_only=True)
        ).value
        interface = p(
            "can.interface", "udp_multicast", _descriptor("python-can interface", read_only=True)
        ).value
        channel = p(
            "can.channel", "239.74.163.2", _descriptor("python-can channel", read_only=True)
        ).value
        bitrate = p(
            "can.bitrate", 1_000_000, _descriptor("bit rate, bit/s (real buses)", read_only=True)
        ).value
        extra = p(
            "can.extra_args",
            '{"hop_limit": 0}',
            _descriptor("extra can.Bus keyword arguments as a JSON object", read_only=True),
        ).value
        port = p(
            "can.port",
            0,
            _descriptor("udp_multicast port (0: python-can's default 43113)", read_only=True),
        ).value
        self.rtf = p(
            "real_time_factor",
            1.0,
            _descriptor("sim s per wall s; 0 = as fast as possible", float_range=(0.0, 100.0)),
        ).value
        gui = p(
            "gui", False, _descriptor("open the PyBullet GUI (needs a display)", read_only=True)
        ).value
        seed = p("seed", 1, _descriptor("seed of the sensor noise", read_only=True)).value
        joint_friction = p(
            "joint_friction", True, _descriptor("truth friction in the drives", read_only=True)
        ).value
        wrist = p(
            "wrist_coupling",
            "dauj",
            _descriptor(
                "how wrist_m1/wrist_m3 move wrist_yaw/wrist_pitch: 'dauj' (mrr_wrist.dauj "
                "relations) or 'identity' (m1 -> yaw, m3 -> pitch)",
                read_only=True,
            ),
        ).value
        defaults = DoorParams()
        door = DoorParams(
            width=p(
                "door.width", defaults.width, _descriptor("door width, m", read_only=True)
            ).value,
            knob_radius=p(
                "door.knob_radius",
                defaults.knob_radius,
                _descriptor("hinge to knob, m", read_only=True),
            ).value,
            knob_height=p(
                "door.knob_height",
                defaults.knob_height,
                _descriptor("knob height, m", read_only=True),
            ).value,
            friction_moment=p(
                "door.friction_moment",
                defaults.friction_moment,
                _descriptor("pivot friction moment M_f, N·m", float_range=(0.0, 30.0)),
            ).value,
            viscous=p(
                "door.viscous",
                defaults.viscous,
                _descriptor("hinge viscous friction, N·m·s/rad", read_only=True),
            ).value,
            mass=p("door.mass", defaults.mass, _descriptor("panel mass, kg", read_only=True)).value,
            closer_stiffness=p(
                "door.closer_stiffness",
                defaults.closer_stiffness,
                _descriptor(
                    "door closer spring k, N·m/rad (0: no closer)",
                    read_only=True,
                    float_range=(0.0, 25.0),
                ),
            ).value,
            closer_preload=p(
                "door.closer_preload",
                defaults.closer_preload,
                _descriptor(
                    "door closer preload at the closed position, N·m",
                    read_only=True,
                    float_range=(0.0, 10.0),
                ),
            ).value,
            hinge_side=p(
                "door.hinge_side",
                defaults.hinge_side,
                _descriptor(
                    "'left' (the thesis's door) or 'right' (mirrored: the knob at -y), the "
                    "hinge as seen from the arm facing the door",
                    read_only=True,
                ),
            ).value,
        )
        cart_xyz = [
            p(
                f"cart.{k}",
                math.nan,
                _descriptor(f"initial cart {k} (NaN: App. B)", read_only=True),
            ).value
            for k in ("x", "y", "yaw")
        ]
        self.cart_command_timeout = p(
            "cart.command_timeout",
            0.5,
            _descriptor(
                "the cart stops when no /sim/cart_velocity came for this long (sim time), s",
                read_only=True,
                float_range=(0.01, 10.0),
            ),
        ).value
        self.grasp_tolerance = p(
            "grasp_tolerance",
            0.02,
            _descriptor(
                "largest tool-to-knob distance for /sim/grasp, m", float_range=(0.001, 0.2)
            ),
        ).value
        grip_force = p(
            "grip_force",
            150.0,
            _descriptor(
                "the gripper's holding force once closed, N (a pull beyond it slips)",
                read_only=True,
                float_range=(1.0, 5000.0),
            ),
        ).value
        closing_time = p(
            "grasp_closing_time",
            0.3,
            _descriptor(
                "the fingers' closing: the grip and its hold ramp up to grip_force over "
                "it, s (0: closed at once); /sim/grasp answers when it is over",
                read_only=True,
                float_range=(0.0, 5.0),
            ),
        ).value
        grip_gains = {
            name: p(
                name,
                default,
                _descriptor(text, read_only=True, float_range=(0.0, top)),
            ).value
            for name, default, top, text in (
                ("grip_stiffness", 5.0e3, 1e6,
                 "the fingers' stiffness, N/m (0: a rigid grasp, a fixed constraint)"),
                ("grip_damping", 50.0, 1e4, "the fingers' damping, N*s/m"),
                ("grip_rotational_stiffness", 200.0, 1e5,
                 "the fingers' rotational stiffness, N*m/rad"),
                ("grip_rotational_damping", 0.1, 1e3,
                 "the fingers' rotational damping, N*m*s/rad"),
            )
        }  # fmt: skip
        self.max_lag = p(
            "pacing_max_lag",
            Pacer.MAX_LAG,
            _descriptor(
                "paced: behind the wall clock by more than this, s, give the lag up and "
                "resynchronise (an outage, not jitter); less is caught up at pacing_catch_up",
                read_only=True,
                float_range=(0.0, 10.0),
            ),
        ).value
        self.catch_up = p(
            "pacing_catch_up",
            Pacer.CATCH_UP,
            _descriptor(
                "paced and behind: largest pace while catching up, times real_time_factor "
                "(never a burst the wall-clock hosts cannot follow)",
                read_only=True,
                float_range=(1.01, 4.0),
            ),
        ).value
        clock_rate = p(
            "clock_rate",
            250.0,
            _descriptor(
                "rate of /clock in sim time, Hz (every step at 1000; each use_sim_time node "
                "handles every /clock message in Python, so less is kinder to a small machine)",
                read_only=True,
                float_range=(10.0, 1000.0),
            ),
        ).value
        self.realtime_priority = p(
            "realtime_priority",
            0,
            _descriptor(
                "SCHED_FIFO priority of the physics and firmware thread, 1..99 (0: normal "
                "scheduling); a stand-in for the modules' own DSPs, which never wait for a host",
                read_only=True,
                int_range=(0, 99),
            ),
        ).value
        truth_rate = p(
            "truth_rate",
            100.0,
            _descriptor(
                "rate of the ground-truth topics, Hz", read_only=True, float_range=(1.0, 1000.0)
            ),
        ).value

        self.declare_parameter(
            "disconnected_modules",
            [""],
            _descriptor(
                "fault injection: modules whose CAN cable is cut, [''] for none; their "
                "frames are lost both ways and their own watchdog holds them (settable live: "
                "`ros2 param set /sim disconnected_modules \"['shoulder']\"`)"
            ),
        )
        waist_start = p(
            "arm.waist_start",
            0.0,
            _descriptor(
                "initial waist angle, rad: the App. B pose turned by it, with the wrist yaw "
                "turned back so the gripper still faces the door (thesis 5.4.2); give the cart "
                "pose that goes with it",
                read_only=True,
                float_range=(-math.pi / 2, math.pi / 2),
            ),
        ).value
        cart = None if any(math.isnan(v) for v in cart_xyz) else CartPose(*cart_xyz)
        joints = None
        if waist_start:
            joints = {"waist": float(waist_start), "wrist_yaw": -float(waist_start)}
        params = WorldParams(
            assembly=str(assembly),
            door=door,
            cart=cart,
            joints=joints,
            grasp_tolerance=float(self.grasp_tolerance),
            grip_force=float(grip_force),
            grasp_closing_time=float(closing_time),
            **{name: float(value) for name, value in grip_gains.items()},
            joint_friction=bool(joint_friction),
            wrist=str(wrist),
        )
        try:
            extra_args = json.loads(extra) if extra else {}
        except json.JSONDecodeError as exc:
            raise SimConfigError(f"can.extra_args is not a JSON object: {exc}") from exc
        if not isinstance(extra_args, dict):
            raise SimConfigError("can.extra_args must be a JSON object")
        if interface == "udp_multicast" and int(extra_args.get("hop_limit", 1)) != 0:
            raise SimConfigError('can.extra_args needs "hop_limit": 0 for udp_multicast')
        bus_kwargs = {"interface": interface, "channel": channel, **extra_args}
        if interface == "udp_multicast" and int(port):
            bus_kwargs["port"] = int(port)
        if interface not in ("virtual", "udp_multicast"):
            bus_kwargs["bitrate"] = int(bitrate)

        self.world = World(params, gui=bool(gui))
        try:
            self.bus = can.Bus(**bus_kwargs)
            enlarge_receive_buffer(self.bus)
        except (can.CanError, OSError, ValueError) as exc:
            self.world.close()
            raise SimConfigError(f"cannot open the CAN bus {bus_kwargs}: {exc}") from exc
        self.sim = ArmSim(self.world, self.bus, seed=int(seed), on_error=self._on_bus_error)
        self.sim.disconnect([n for n in self.get_parameter("disconnected_modules").value if n])
        self.pacer = Pacer(
            float(self.rtf), max_lag=float(self.max_lag), catch_up=float(self.catch_up)
        )
        self.lock = threading.Lock()
        self._stop = threading.Event()
        #: physics steps that took STEP_STALL or longer (_check_stall)
        self.step_stalls = 0
        #: the collector's time, to tell a collector pass from the physics in a stall
        self._collector = CollectorClock()
        self._collector_seen = 0.0
        self._last_step_end = math.inf
        self._last_stall_log = -math.inf
        self._truth_every = max(1, round(1.0 / (truth_rate * params.time_step)))
        self._clock_every = max(1, round(1.0 / (clock_rate * params.time_step)))
        self._wall_start = time.monotonic()
        self._rtf_window = (time.monotonic(), 0.0)
        self.measured_rtf = 0.0

        self.clock_pub = self.create_publisher(Clock, "/clock", CLOCK_QOS)
        self.door_pub = self.create_publisher(DoorState, "/sim/door", TRUTH_QOS)
        self.cart_pub = self.create_publisher(PoseStamped, "/sim/cart_pose", TRUTH_QOS)
        self.odom_pub = self.create_publisher(Odometry, "/odom", TRUTH_QOS)
        self._odom_origin: CartPose | None = None
        self.joint_pub = self.create_publisher(JointState, "/sim/joint_states", TRUTH_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        # Taken by the physics loop (CycleInputs), not dispatched by the executor: at the
        # supervisor's 250 Hz each dispatch woke the executor and took the GIL from the physics.
        self._inputs = CycleInputs(self)
        self._inputs.subscribe(Twist, "/sim/cart_velocity", self._on_cart_velocity, COMMAND_QOS)
        self._cart_command_time: float | None = None  # sim time of the last cart command
        self._last_cart_warning = -math.inf  # monotonic time of the last refused-command log
        #: times the cart was stopped because its commands stopped coming
        self.cart_timeouts = 0
        self.create_service(Trigger, "/sim/grasp", self._on_grasp)
        self.create_service(Trigger, "/sim/release", self._on_release)
        self.create_service(Trigger, "/sim/reset", self._on_reset)
        self.create_service(SetCartPose, "/sim/set_cart_pose", self._on_set_cart_pose)
        self.create_service(Snapshot, "/sim/snapshot", self._on_snapshot)
        self.add_on_set_parameters_callback(self._on_parameters)
        self.create_timer(1.0, self._publish_diagnostics)
        #: the physics thread's scheduling, for /diagnostics (set when the thread starts)
        self.scheduling = "not started"
        self._thread = threading.Thread(target=self._run, name="sim-physics", daemon=True)
        modules = ", ".join(f"{m.name}={m.firmware.node_id}" for m in self.sim.modules)
        self.get_logger().info(
            f"sim: assembly {assembly}, modules {modules} on {bus_kwargs}, "
            f"real_time_factor {self.rtf:g}, door M_f {door.friction_moment:g} N·m"
        )

    # ------------------------------------------------------------------ physics thread
    def start(self) -> None:
        """Start the physics loop (call after construction, before spinning)."""
        self._thread.start()

    def stop(self) -> None:
        """Stop the physics loop and wait for it (bounded)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        problem = make_realtime(int(self.realtime_priority))
        if problem is not None:
            self.get_logger().warning(f"physics thread: {problem}")
        self.scheduling = describe_scheduling()
        # SIGINT may shut the context down while the loop is publishing
        with ignore_shutdown_race(self.context):
            self._physics_loop()

    def _physics_loop(self) -> None:
        dt = self.world.params.time_step
        while not self._stop.is_set() and self.context.ok():
            wait = self.pacer.wait_time(self.world.time + dt)
            if wait > 0.0:
                # Answer host frames while waiting for the wall clock.
                with self.lock:
                    self.sim.receive(timeout=min(wait, 0.002))
                continue
            began = time.monotonic()
            with self.lock:
                locked = time.monotonic()
                self.sim.receive()
                if self.world.steps % self._clock_every == 0:
                    self._take_cart_commands()
                self.sim.step()
                stepped = time.monotonic()
                if self.world.steps % self._clock_every == 0:
                    self.clock_pub.publish(Clock(clock=_stamp(self.world.time)))
                if self.world.steps % self._truth_every == 0:
                    self._publish_truth()
            self._check_stall(began, locked, stepped, time.monotonic())

    def _check_stall(self, began: float, locked: float, stepped: float, ended: float) -> None:
        # The stand-in firmware answers the host every step: a step that takes this long
        # silences every module (the host declares them lost after 3 cycles + 35 ms). Say where.
        # beyond the wall time a step is paced to (dt / real_time_factor)
        rtf = float(self.rtf)
        paced = self.world.params.time_step / rtf if rtf > 0.0 else 0.0
        gap = began - self._last_step_end - paced
        self._last_step_end = ended
        collected = self._collector.total - self._collector_seen
        self._collector_seen = self._collector.total
        if ended - began < STEP_STALL and gap < STEP_STALL:
            return
        self.step_stalls += 1
        parts = {
            "between steps (the thread did not run: descheduled, or another thread held "
            "the interpreter)": gap,
            "waiting for the sim's lock (a service call)": locked - began,
            "firmware and physics": stepped - locked,
            "publishing /clock and the truth": ended - stepped,
        }
        worst = max(parts, key=lambda k: parts[k])
        # throttled here: rclpy's throttle reads the caller's source file, on this thread
        if ended - self._last_stall_log < 1.0:
            return
        self._last_stall_log = ended
        self.get_logger().warning(
            f"sim step stalled {1e3 * (ended - began + max(gap, 0.0)):.1f} ms, "
            f"{1e3 * parts[worst]:.1f} ms of it "
            f"{worst}; the garbage collector ran {1e3 * collected:.1f} ms of it "
            f"(stall {self.step_stalls}): the modules were silent meanwhile"
        )

    def _publish_truth(self) -> None:
        stamp = _stamp(self.world.time)
        truth = self.world.door_truth()
        door = DoorState()
        door.header.stamp = stamp
        door.header.frame_id = "tool"
        door.angle = truth.angle
        door.velocity = truth.velocity
        door.knob_force_peak = self.world.take_knob_force_peak()
        (
            door.knob_wrench.force.x,
            door.knob_wrench.force.y,
            door.knob_wrench.force.z,
        ) = truth.force
        (
            door.knob_wrench.torque.x,
            door.knob_wrench.torque.y,
            door.knob_wrench.torque.z,
        ) = truth.torque
        self.door_pub.publish(door)
        pose = self.world.cart_pose()
        cart = PoseStamped()
        cart.header.stamp = stamp
        cart.header.frame_id = "world"
        cart.pose.position.x, cart.pose.position.y = pose.x, pose.y
        cart.pose.orientation.z = math.sin(0.5 * pose.yaw)
        cart.pose.orientation.w = math.cos(0.5 * pose.yaw)
        self.cart_pub.publish(cart)
        self.odom_pub.publish(self._odometry(pose, stamp))
        joints = JointState()
        joints.header.stamp = stamp
        joints.name = list(self.world.joint_names)
        joints.position = [p.position for p in self.world.plants.values()]
        joints.velocity = [p.velocity for p in self.world.plants.values()]
        joints.effort = [p.measure().output_torque for p in self.world.plants.values()]
        self.joint_pub.publish(joints)

    def _odometry(self, pose: CartPose, stamp: Time) -> Odometry:
        """The base's odometry: the pose relative to where the cart stood first (``odom``)."""
        if self._odom_origin is None:
            self._odom_origin = pose
        origin = self._odom_origin
        c, s = math.cos(origin.yaw), math.sin(origin.yaw)
        dx, dy = pose.x - origin.x, pose.y - origin.y
        yaw = pose.yaw - origin.yaw
        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = "odom"
        odom.child_frame_id = "cart"
        odom.pose.pose.position.x, odom.pose.pose.position.y = c * dx + s * dy, -s * dx + c * dy
        odom.pose.pose.orientation.z = math.sin(0.5 * yaw)
        odom.pose.pose.orientation.w = math.cos(0.5 * yaw)
        vx, vy, yaw_rate = self.world.cart_velocity
        odom.twist.twist.linear.x, odom.twist.twist.linear.y = vx, vy
        odom.twist.twist.angular.z = yaw_rate
        return odom

    def _on_bus_error(self, message: str) -> None:
        self.get_logger().warning(message, throttle_duration_sec=5.0)

    # ------------------------------------------------------------------ callbacks
    def _locked(self) -> bool:
        return self.lock.acquire(timeout=LOCK_TIMEOUT)

    def _on_grasp(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        del request
        if not self._locked():
            response.success, response.message = False, "sim busy; try again"
            return response
        try:
            distance = self.world.grasp(self.grasp_tolerance)
            closing_end = self.world.grasp_closing_end()
        except GraspError as exc:
            response.success, response.message = False, str(exc)
            return response
        finally:
            self.lock.release()
        closed = self._wait_for_closing(closing_end)
        response.success = closed
        response.message = (
            f"grasped the knob; the tool was {distance * 1000:.1f} mm from it"
            if closed
            else "the gripper did not close: the sim stopped stepping"
        )
        return response

    def _wait_for_closing(self, closing_end: float | None) -> bool:
        """Wait, outside the world's lock, until the fingers have closed.

        As a gripper's close command returns when it holds. False when the physics did not get
        there (it stopped stepping).
        """
        if closing_end is None:
            return True
        closing = self.world.params.grasp_closing_time
        deadline = time.monotonic() + closing / max(self.rtf, 0.05) + 2.0
        while time.monotonic() < deadline:
            if self.world.time >= closing_end or not self.world.grasped:
                return self.world.grasped
            time.sleep(0.005)
        return False

    def _on_release(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        del request
        if not self._locked():
            response.success, response.message = False, "sim busy; try again"
            return response
        try:
            held = self.world.release()
        finally:
            self.lock.release()
        response.success = True
        response.message = "released the knob" if held else "the gripper held nothing"
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        del request
        if not self._locked():
            response.success, response.message = False, "sim busy; try again"
            return response
        try:
            self.sim.reset()
        finally:
            self.lock.release()
        response.success = True
        response.message = (
            "world reset to its initial state; modules power-cycled (OFF, brakes on); "
            "sim time keeps running"
        )
        return response

    def _on_set_cart_pose(
        self, request: SetCartPose.Request, response: SetCartPose.Response
    ) -> SetCartPose.Response:
        if not self._locked():
            response.success, response.message = False, "sim busy; try again"
            return response
        try:
            self.world.set_cart_pose(CartPose(request.x, request.y, request.yaw))
            response.success = True
            response.message = (
                f"cart at ({request.x:.3f}, {request.y:.3f}) m, yaw {request.yaw:.3f} rad"
            )
        except SimConfigError as exc:
            response.success, response.message = False, str(exc)
        finally:
            self.lock.release()
        return response

    def _on_snapshot(
        self, request: Snapshot.Request, response: Snapshot.Response
    ) -> Snapshot.Response:
        width = int(request.width) or 960
        height = int(request.height) or 720
        if not (16 <= width <= 4096 and 16 <= height <= 4096):
            response.success, response.message = False, "width and height must be 16..4096"
            return response
        if not request.path:
            response.success, response.message = False, "no path given"
            return response
        if not self._locked():
            response.success, response.message = False, "sim busy; try again"
            return response
        try:
            image = self.world.render(width, height)  # pauses the physics while it renders
        finally:
            self.lock.release()
        try:
            Path(request.path).write_bytes(png_bytes(image))
        except OSError as exc:
            response.success, response.message = (
                False,
                f"cannot write {request.path}: {exc.strerror}",
            )
            return response
        response.success = True
        response.message = f"wrote {width}x{height} PNG to {request.path}"
        return response

    def _take_cart_commands(self) -> None:
        """Apply the queued /sim/cart_velocity commands; stop a cart whose commands stopped."""
        self._inputs.take()
        last = self._cart_command_time
        moving = any(self.world.cart_velocity)
        if moving and last is not None and self.world.time - last > self.cart_command_timeout:
            self.world.set_cart_velocity(0.0, 0.0, 0.0)
            self.cart_timeouts += 1
            self.get_logger().warning(
                f"cart stopped: no /sim/cart_velocity for {self.world.time - last:.2f} s "
                f"(cart.command_timeout {self.cart_command_timeout:g} s)"
            )

    def _on_cart_velocity(self, msg: Twist) -> None:
        # On the physics thread (see _take_cart_commands), which holds the world's lock. A
        # callback that waited for that lock applied the velocities late and unevenly (a turn
        # commanded as -12.1 deg came out as -10.9 deg, and the door-angle estimate, rebased by
        # the commanded turn, ended 1.35 deg off).
        self._cart_command_time = self.world.time
        try:
            self.world.set_cart_velocity(msg.linear.x, msg.linear.y, msg.angular.z)
        except SimConfigError as exc:
            # Throttled here, not by rclpy (whose throttle looks up the caller's source file on
            # every call, about 1 ms each): this runs on the physics thread.
            now = time.monotonic()
            if now - self._last_cart_warning >= 1.0:
                self._last_cart_warning = now
                self.get_logger().warning(f"/sim/cart_velocity ignored: {exc}")

    def _on_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        for param in parameters:
            if param.name == "real_time_factor":
                value = float(param.value)
                with self.lock:
                    self.pacer = Pacer(
                        value, max_lag=float(self.max_lag), catch_up=float(self.catch_up)
                    )
                    self.pacer.restart(self.world.time)
                self.rtf = value
            elif param.name == "door.friction_moment":
                try:
                    with self.lock:
                        self.world.door.set_friction_moment(float(param.value))
                except SimError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
            elif param.name == "grasp_tolerance":
                self.grasp_tolerance = float(param.value)
            elif param.name == "disconnected_modules":
                names = [n for n in param.value if n]
                try:
                    with self.lock:
                        self.sim.disconnect(names)
                except SimConfigError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
                self.get_logger().warning(
                    f"fault injection: CAN cable cut for {', '.join(names)}"
                    if names
                    else "fault injection: every module connected"
                )
        return SetParametersResult(successful=True)

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        wall0, sim0 = self._rtf_window
        sim_now = self.world.time
        if now > wall0:
            self.measured_rtf = (sim_now - sim0) / (now - wall0)
        self._rtf_window = (now, sim_now)
        c = self.sim.counters
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK if not c.last_error else DiagnosticStatus.WARN,
            name="mrr_sim: physics",
            hardware_id="pybullet",
            message=c.last_error or "running",
        )
        values = {
            "sim_time": f"{sim_now:.3f}",
            "real_time_factor_set": f"{self.rtf:g}",
            "real_time_factor_measured": f"{self.measured_rtf:.3f}",
            "rx_frames": str(c.rx_frames),
            "undecodable_frames": str(c.undecodable),
            "cart_command_timeouts": str(self.cart_timeouts),
            "tx_frames": str(c.tx_frames),
            "send_errors": str(c.send_errors),
            "receive_errors": str(c.receive_errors),
            "pacer_resyncs": str(self.pacer.resyncs),
            "door_angle": f"{self.world.door.angle:.4f}",
            "grasped": str(self.world.grasped),
            "scheduling": self.scheduling,
        }
        values.update(self._age_values())
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(array)

    def _age_values(self) -> dict[str, str]:
        """Sensor-to-actuation age, as the modules' firmware measured it (PROTOCOL.md).

        Per module ``<name>.sensor_to_actuation_{p50,p99,max}_ms`` over its last
        AGE_WINDOW COMMANDs; for the arm the same keys without the prefix over all modules'
        windows, ``sensor_to_actuation_samples`` and ``sensor_to_actuation_histogram``: every
        age since the modules were built (this process, or the last reset), AGE_BIN wide
        bins, from which the evaluator takes a run's figures (``format_histogram``).
        """
        with self.lock:  # the physics thread appends to them: copies only, under the lock
            taken = [
                (m.name, m.firmware.age_array(), m.firmware.age_histogram())
                for m in self.sim.modules
            ]
        values: dict[str, str] = {}
        for name, ages, _ in taken:
            p50, p99, top = window_figures(ages)
            window = {
                "sensor_to_actuation_p50_ms": p50 * 1e3,
                "sensor_to_actuation_p99_ms": p99 * 1e3,
                "sensor_to_actuation_max_ms": top * 1e3,
            }
            values.update({f"{name}.{key}": f"{value:.3f}" for key, value in window.items()})
        every = np.concatenate([ages for _, ages, _ in taken]) if taken else np.zeros(0)
        p50, p99, top = window_figures(every)
        values["sensor_to_actuation_p50_ms"] = f"{p50 * 1e3:.3f}"
        values["sensor_to_actuation_p99_ms"] = f"{p99 * 1e3:.3f}"
        values["sensor_to_actuation_max_ms"] = f"{top * 1e3:.3f}"
        merged = merge_histograms([histogram for _, _, histogram in taken])
        values["sensor_to_actuation_samples"] = str(sum(merged.values()))
        values["sensor_to_actuation_bin_ms"] = f"{AGE_BIN * 1e3:g}"
        values["sensor_to_actuation_histogram"] = format_histogram(merged)
        return values

    def destroy_node(self) -> None:
        """Stop the physics, close the bus and PyBullet."""
        self.stop()
        self._inputs.destroy()
        try:
            self.sim.close()
            self.bus.shutdown()
        finally:
            self.world.close()
        super().destroy_node()


#: GIL switch interval for the sim process, s. The 1 kHz physics thread shares the interpreter
#: with the executor; Python's default (5 ms) would let a busy callback hold it for 5 steps.
SWITCH_INTERVAL = 2e-4


def main(args: list[str] | None = None) -> None:
    """Entry point ``sim``."""
    set_switch_interval(SWITCH_INTERVAL)
    rclpy.init(args=args)
    node = None
    try:
        node = SimNode()
        # What is built so far (PyBullet world, description, firmware models) lives as long
        # as the process: keep it out of the cyclic collector's full passes.
        freeze_startup()
        node.start()
        with quiet_shutdown():
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SimError as exc:
        # a configuration error: explain it, no traceback
        rclpy.logging.get_logger("sim").fatal(str(exc))
        raise SystemExit(2) from None
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
