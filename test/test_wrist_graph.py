"""The wrist node on two joint drivers on the emulated firmware, as real processes.

``module_sim`` serves the motor modules ``wrist_m1`` and ``wrist_m3`` over python-can
udp_multicast (hop_limit 0); two ``joint_driver`` processes bridge them to ROS; the ``wrist``
node turns pitch/yaw commands into motor commands. ``module_sim`` has no DAUJ: its two motors
are independent 1-DoF plants, so the torque that "arrives at the pitch/yaw joints" is what the
two motors apply, mapped through the DAUJ by this test itself: the motor torque each module
reports through its motor current, and an output Jacobian taken by finite differences of
``dauj.forward`` (not the node's J1, J2), at the measured motor angles.

Commanded motor torques stay below the modules' breakaway friction (about 15 N·m in the
MRR2 truth model), so the motors hold still and each configuration stays where it was put.
"""

from __future__ import annotations

import itertools
import math
import os
import random
import threading
import time

import numpy as np
import pytest
import rclpy
from mrr_sim.module_firmware import MODULE_TYPES
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

from mrr_msgs.msg import ModuleState, WristCommand, WristState
from mrr_msgs.srv import SetMode
from mrr_wrist import dauj

pytestmark = pytest.mark.graph

MOTORS = ("wrist_m1", "wrist_m3")
RATE = 100.0  # driver cycle rate, Hz
TORQUE_PER_AMP = MODULE_TYPES["mrr2"]["torque_per_amp"]  # N·m per A, the MRR2 motor constant
_ports = itertools.count()


def _port() -> int:
    return 20000 + (os.getpid() * 53 + next(_ports) * 7919 + random.randrange(1000)) % 30000


class Observer:
    """An rclpy node of the test, in its own context, spun in a thread.

    ``make_nodes(context)`` may add nodes to spin in the same executor (the in-process graph).
    """

    def __init__(self, make_nodes=None) -> None:
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.extra_nodes = make_nodes(self.context) if make_nodes is not None else []
        self.node = rclpy.create_node("wrist_graph_observer", context=self.context)
        qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.wrist: list[WristState] = []
        self.motors: dict[str, list[ModuleState]] = {m: [] for m in MOTORS}
        self.node.create_subscription(WristState, "/mrr/wrist/state", self.wrist.append, qos)
        for motor in MOTORS:
            self.node.create_subscription(
                ModuleState, f"/mrr/{motor}/state", self.motors[motor].append, qos
            )
        self.command_pub = self.node.create_publisher(WristCommand, "/mrr/wrist/command", 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        for node in self.extra_nodes:
            self.executor.add_node(node)
        self.stopping = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self.stopping and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except (rclpy.executors.ExternalShutdownException, rclpy.executors.ShutdownException):
                return

    def wait_wrist(self, predicate, timeout: float = 30.0, processes=()) -> WristState:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.wrist and predicate(self.wrist[-1]):
                return self.wrist[-1]
            for proc in processes:
                if not proc.alive():
                    raise AssertionError(f"{proc.name} exited early:\n{proc.output()[-2000:]}")
            time.sleep(0.01)
        raise AssertionError(f"wrist state condition not met; last {self.wrist[-1:]}")

    def set_mode(self, mode: int, timeout: float = 15.0):
        client = self.node.create_client(SetMode, "/mrr/wrist/set_mode")
        try:
            assert client.wait_for_service(timeout_sec=timeout), "/mrr/wrist/set_mode missing"
            future = client.call_async(SetMode.Request(mode=mode))
            deadline = time.monotonic() + timeout
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.01)
            assert future.done(), "/mrr/wrist/set_mode did not answer"
            return future.result()
        finally:
            self.node.destroy_client(client)

    def command(self, yaw: float, pitch: float) -> None:
        msg = WristCommand()
        msg.setpoint = [yaw, pitch]
        self.command_pub.publish(msg)

    def close(self) -> None:
        self.stopping = True
        self.thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)
        for node in self.extra_nodes:
            node.destroy_node()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def observer_factory():
    made = []

    def make(make_nodes=None) -> Observer:
        made.append(Observer(make_nodes))
        return made[-1]

    yield make
    for observer in made:
        observer.close()


def _start_graph(group, port: int) -> list:
    sim = group.start(
        "mrr_sim",
        "module_sim",
        "--port",
        str(port),
        "--module",
        "wrist_m1:4",
        "--module",
        "wrist_m3:5",
        # Generous timeouts (module watchdog here, module_timeout of the drivers below): this
        # 2-core machine is shared, and loss detection is not what this test is about.
        "--set",
        "watchdog_timeout=1.0",
        name="module_sim",
    )
    for motor in MOTORS:
        group.start(
            "mrr_joint_driver",
            "joint_driver",
            "--ros-args",
            "-r",
            "__ns:=/mrr",
            "-r",
            f"__node:={motor}",
            "-p",
            f"can.port:={port}",
            "-p",
            f"control_rate:={RATE}",
            "-p",
            "module_timeout:=1.0",
            "-p",
            # the driver writes this watchdog to its module on connect
            "module_watchdog_timeout:=1.0",
            name=f"driver_{motor}",
        )
    group.start(
        "mrr_wrist",
        "wrist",
        "--ros-args",
        "-p",
        "control_rate:=100.0",
        "-p",
        "state_timeout:=0.5",
        "-p",
        "service_timeout:=5.0",
        name="wrist",
    )
    return [sim]


def _fd_output_jacobian(theta1: float, theta3: float) -> np.ndarray:
    """d(pitch, yaw)/d(theta1, theta3) by central differences of forward alone."""
    h = 1e-6
    cols = []
    for step in ((h, 0.0), (0.0, h)):
        plus = np.array(dauj.forward(theta1 + step[0], theta3 + step[1], dauj.DEFAULT_PHI))
        minus = np.array(dauj.forward(theta1 - step[0], theta3 - step[1], dauj.DEFAULT_PHI))
        cols.append((plus - minus) / (2 * h))
    return np.column_stack(cols)


def _motor_faults(observer: Observer) -> dict[str, str]:
    return {m: s[-1].fault_message for m, s in observer.motors.items() if s}


def _module_angles(yaw: float, pitch: float) -> tuple[float, float]:
    theta = dauj.inverse(*dauj.arm_joints_to_dauj(yaw, pitch), dauj.DEFAULT_PHI)
    q1, q3 = dauj.motor_to_module_angles(*theta)
    return dauj.wrap_angle(q1), dauj.wrap_angle(q3)


def _torque_scenario(observer: Observer, processes=()) -> None:
    """Move to configurations away from the singularity, command joint torques, compare."""
    observer.wait_wrist(
        lambda s: s.mode == ModuleState.MODE_OFF and not s.status & ModuleState.STATUS_MODULE_LOST,
        timeout=60.0,
        processes=processes,
    )
    # (yaw, pitch) configurations away from the straight wrist, and their joint torques, N·m.
    cases = [((0.25, 0.15), (12.0, -8.0)), ((-0.20, 0.30), (-10.0, -14.0))]
    for (yaw, pitch), (tau_yaw, tau_pitch) in cases:
        q1, q3 = _module_angles(yaw, pitch)
        # inside the motor modules' +-90 deg range (mrr_model.modules)
        assert max(abs(q1), abs(q3)) < math.radians(85.0), (q1, q3)

        response = observer.set_mode(ModuleState.MODE_POSITION)
        assert response.success, (response.message, _motor_faults(observer))
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            observer.command(yaw, pitch)
            state = observer.wrist[-1]
            if abs(state.position[0] - yaw) < 2e-3 and abs(state.position[1] - pitch) < 2e-3:
                break
            time.sleep(0.05)
        else:
            raise AssertionError(f"wrist did not reach {(yaw, pitch)}: {observer.wrist[-1]}")
        time.sleep(0.5)

        response = observer.set_mode(ModuleState.MODE_TORQUE)
        assert response.success, (response.message, _motor_faults(observer))
        start = time.monotonic()
        while time.monotonic() - start < 1.0:  # settle: torque slew, command stream
            observer.command(tau_yaw, tau_pitch)
            time.sleep(0.02)
        counts = {m: len(observer.motors[m]) for m in MOTORS}
        # at least 1.5 s and 100 states of each motor (the machine may be slow)
        while time.monotonic() - start < 2.5 or any(
            len(observer.motors[m]) - counts[m] < 100 for m in MOTORS
        ):
            assert time.monotonic() - start < 60.0, "too few motor states"
            observer.command(tau_yaw, tau_pitch)
            time.sleep(0.02)
        samples = {m: observer.motors[m][counts[m] :] for m in MOTORS}
        assert all(len(s) > 50 for s in samples.values()), {m: len(s) for m, s in samples.items()}
        not_torque = [
            (m, s.mode, s.fault_message) for m in MOTORS for s in samples[m] if s.mode != 2
        ]
        assert not not_torque, not_torque[:3]

        position = {m: np.mean([s.position for s in samples[m]]) for m in MOTORS}
        spread = {m: np.ptp([s.position for s in samples[m]]) for m in MOTORS}
        assert max(spread.values()) < 1e-3, f"motors moved: {spread}"
        motor_torque = np.array(
            [np.mean([s.motor_current for s in samples[m]]) * TORQUE_PER_AMP for m in MOTORS]
        )
        theta = dauj.module_to_motor_angles(position["wrist_m1"], position["wrist_m3"])
        jac = _fd_output_jacobian(*theta)
        tau_pitch_out, tau_yaw_out = np.linalg.solve(jac.T, motor_torque)  # virtual work
        arrived = np.array(dauj.dauj_to_arm_joints(tau_pitch_out, tau_yaw_out))
        commanded = np.array([tau_yaw, tau_pitch])
        print(f"(yaw, pitch) = {(yaw, pitch)} rad: commanded {commanded} N·m, arrived {arrived}")
        np.testing.assert_allclose(arrived, commanded, rtol=0.01)

        # The wrist's own estimate of the joint torques agrees and is flagged reliable.
        state = observer.wrist[-1]
        assert state.mode == ModuleState.MODE_TORQUE and state.torque_reliable
        np.testing.assert_allclose(np.array(state.torque), commanded, rtol=0.01)
        np.testing.assert_allclose(np.array(state.torque_command), commanded, rtol=1e-9)


def test_commanded_pitch_yaw_torque_arrives_at_the_joints(process_group, observer_factory) -> None:
    """The acceptance test: real processes (module_sim, two joint_driver, wrist) over UDP."""
    processes = _start_graph(process_group, _port())
    _torque_scenario(observer_factory(), processes)


def test_same_chain_in_process_over_a_virtual_bus(observer_factory) -> None:
    """The same chain and check in one process: module_sim's serve loop on a virtual bus."""
    import can
    from mrr_joint_driver.joint_driver_node import JointDriverNode
    from mrr_sim.module_sim_node import ModuleSimulator, build_module
    from mrr_wrist.wrist_node import WristNode
    from rclpy.parameter import Parameter

    channel = f"test_wrist_graph_{os.getpid()}_{next(_ports)}"
    sim_bus = can.Bus(interface="virtual", channel=channel)
    # One executor thread serves four nodes here, so the host can stall beyond the modules'
    # 50 ms watchdog on this shared machine; the watchdog is not what this test is about.
    relaxed = {"watchdog_timeout": 1.0}
    sim = ModuleSimulator(
        sim_bus,
        [
            build_module("wrist_m1", 4, "mrr2", seed=1, overrides=relaxed),
            build_module("wrist_m3", 5, "mrr2", seed=2, overrides=relaxed),
        ],
    )
    sim_thread = threading.Thread(target=sim.run, daemon=True)
    sim_thread.start()

    def make_nodes(context):
        drivers = [
            JointDriverNode(
                context=context,
                cli_args=["--ros-args", "-r", f"__node:={motor}", "-r", "__ns:=/mrr"],
                parameter_overrides=[
                    Parameter("can.interface", value="virtual"),
                    Parameter("can.channel", value=channel),
                    Parameter("control_rate", value=RATE),
                    # one executor thread serves four nodes here: allow late module frames
                    Parameter("module_timeout", value=1.0),
                    Parameter("module_watchdog_timeout", value=1.0),
                ],
            )
            for motor in MOTORS
        ]
        wrist = WristNode(
            context=context,
            parameter_overrides=[
                Parameter("control_rate", value=100.0),
                Parameter("state_timeout", value=0.5),
                Parameter("service_timeout", value=5.0),
            ],
        )
        return [*drivers, wrist]

    try:
        _torque_scenario(observer_factory(make_nodes))
    finally:
        sim.running = False
        sim_thread.join(timeout=2.0)
        sim_bus.shutdown()
