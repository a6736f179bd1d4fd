"""The arm controller on the emulated firmware, as real processes.

``module_sim --arm`` serves the six modules over python-can udp_multicast (hop_limit 0) with
the firmware's default watchdog (50 ms); ``arm_controller`` drives them with the drivers'
default timeouts, hosting ``/mrr/<module>``, ``/mrr/wrist`` and ``/mrr/supervisor``:

- the wrist's mode change, one service call, switches both of its motors in one loop cycle:
  their states show the new firmware mode from the same cycle on;
- the hosted nodes keep the standalone nodes' interfaces (a driver's ``~/set_mode``);
- a kill -9 of the controller leaves the modules to their watchdog: they stop being driven.
"""

from __future__ import annotations

import itertools
import os
import random
import signal
import threading
import time
from pathlib import Path

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy

from mrr_msgs.msg import ModuleState
from mrr_msgs.srv import SetMode

pytestmark = pytest.mark.graph

REPO = Path(__file__).resolve().parents[1]
PARAMS = [
    REPO / "src/mrr_joint_driver/config/arm_modules.yaml",
    REPO / "src/mrr_wrist/config/wrist.yaml",
    REPO / "src/mrr_supervisor/config/supervisor.yaml",
]
MODULES = ("waist", "shoulder", "elbow", "wrist_m1", "wrist_m3", "gripper_roll")
POSITION = ModuleState.MODE_POSITION
PERIOD = 1.0 / 250.0
_ports = itertools.count()


def _port() -> int:
    return 20000 + (os.getpid() * 61 + next(_ports) * 7919 + random.randrange(1000)) % 30000


class Observer:
    """The test's node (mrr_ros_common.background.BackgroundNode); keeps every module state."""

    def __init__(self) -> None:
        from mrr_ros_common.background import BackgroundNode

        self._background = BackgroundNode("arm_controller_observer")
        self.node = self._background.node
        qos = QoSProfile(depth=500, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.states: dict[str, list[ModuleState]] = {m: [] for m in MODULES}
        self.lock = threading.Lock()
        for module in MODULES:
            self.node.create_subscription(
                ModuleState, f"/mrr/{module}/state", self._keep(module), qos
            )

    def _keep(self, module: str):
        def callback(msg: ModuleState) -> None:
            with self.lock:
                self.states[module].append(msg)

        return callback

    def latest(self, module: str) -> ModuleState | None:
        with self.lock:
            return self.states[module][-1] if self.states[module] else None

    def history(self, module: str) -> list[ModuleState]:
        with self.lock:
            return list(self.states[module])

    def call_set_mode(self, service: str, mode: int, timeout: float = 10.0) -> SetMode.Response:
        return self._background.call(SetMode, service, SetMode.Request(mode=mode), timeout)

    def close(self) -> None:
        self._background.close()


@pytest.fixture
def observer():
    made = Observer()
    yield made
    made.close()


def _stamp(msg: ModuleState) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _start(group, port: int):
    sim = group.start("mrr_sim", "module_sim", "--arm", "--port", str(port), name="module_sim")
    args = ["--ros-args", "-r", "__ns:=/mrr"]
    for params in PARAMS:
        args += ["--params-file", str(params)]
    args += ["-p", f"can.port:={port}"]  # after the params files: it wins
    controller = group.start("mrr_arm_controller", "arm_controller", *args, name="controller")
    return sim, controller


def _wait_connected(observer: Observer, processes, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for proc in processes:
            assert proc.alive(), f"{proc.name} exited early:\n{proc.output()[-2000:]}"
        latest = [observer.latest(m) for m in MODULES]
        if all(s is not None and not s.status & ModuleState.STATUS_MODULE_LOST for s in latest):
            return
        time.sleep(0.05)
    raise AssertionError(f"modules not all connected: {[observer.latest(m) for m in MODULES]}")


def _first_in(history: list[ModuleState], mode: int, after: float) -> float:
    for msg in history:
        if _stamp(msg) >= after and msg.firmware_mode == mode:
            return _stamp(msg)
    raise AssertionError(f"no state in firmware mode {mode} after {after}")


def test_a_wrist_mode_change_switches_both_motors_in_one_cycle(process_group, observer) -> None:
    sim, controller = _start(process_group, _port())
    _wait_connected(observer, (sim, controller))
    before = _stamp(observer.latest("wrist_m1"))
    response = observer.call_set_mode("/mrr/wrist/set_mode", POSITION)
    assert response.success, response.message
    time.sleep(0.5)
    m1 = _first_in(observer.history("wrist_m1"), POSITION, before)
    m3 = _first_in(observer.history("wrist_m3"), POSITION, before)
    # the two COMMANDs left in one burst; the states of one cycle carry one stamp
    assert abs(m1 - m3) <= PERIOD + 1e-6, (m1, m3)
    # a hosted driver's own service, as the standalone driver has it
    response = observer.call_set_mode("/mrr/elbow/set_mode", POSITION)
    assert response.success, response.message
    time.sleep(0.3)
    assert observer.latest("elbow").firmware_mode == POSITION
    assert controller.alive() and sim.alive()


def test_a_killed_controller_leaves_the_modules_to_their_watchdog(process_group, observer) -> None:
    port = _port()
    sim, controller = _start(process_group, port)
    _wait_connected(observer, (sim, controller))
    for module in ("shoulder", "elbow"):
        assert observer.call_set_mode(f"/mrr/{module}/set_mode", POSITION).success
    time.sleep(0.3)
    os.kill(controller.popen.pid, signal.SIGKILL)
    time.sleep(0.5)
    # a driver started afterwards reads what the module did on its own: its watchdog tripped
    # (50 ms without a command), it holds, then brakes: FAULT, HOST_WATCHDOG
    args = ["--ros-args", "-r", "__ns:=/mrr", "-r", "__node:=shoulder"]
    args += ["--params-file", str(PARAMS[0]), "-p", f"can.port:={port}"]
    process_group.start("mrr_joint_driver", "joint_driver", *args, name="late_driver")
    deadline = time.monotonic() + 30.0
    seen = observer.history("shoulder")
    while time.monotonic() < deadline:
        fresh = observer.history("shoulder")[len(seen) :]
        if any(m.fault_code == ModuleState.FAULT_HOST_WATCHDOG for m in fresh):
            break
        time.sleep(0.05)
    fresh = observer.history("shoulder")[len(seen) :]
    assert any(
        m.fault_code == ModuleState.FAULT_HOST_WATCHDOG
        and m.firmware_mode == ModuleState.MODE_FAULT
        for m in fresh
    ), fresh[-1:] or "no state from the late driver"
    assert sim.alive()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_stopped_controller_commands_every_module_to_hold_before_it_exits(
    process_group, observer, sig
) -> None:
    """Shutdown is a safe state (issue 22): on SIGTERM or SIGINT the controller's last frame
    to every module is a COMMAND: POSITION at the measured position for those in an active
    mode (the shoulder in TORQUE here), OFF for the rest; it exits cleanly, and the modules'
    own watchdogs then brake them after the hold time."""
    import can
    from mrr_protocol.codec import Frame
    from mrr_protocol.exceptions import UnknownFrameId

    from mrr_protocol import codec

    port = _port()
    sim, controller = _start(process_group, port)
    _wait_connected(observer, (sim, controller))
    assert observer.call_set_mode("/mrr/shoulder/set_mode", ModuleState.MODE_TORQUE).success
    time.sleep(0.5)
    shoulder = observer.latest("shoulder")
    assert shoulder.firmware_mode == ModuleState.MODE_TORQUE
    spy = can.Bus(interface="udp_multicast", channel="239.74.163.2", port=port, hop_limit=0)
    last: dict[int, codec.Decoded] = {}
    done = threading.Event()

    def listen() -> None:  # drained all along: a full socket buffer would drop the last frames
        while not done.is_set():
            message = spy.recv(timeout=0.05)
            if message is None or message.is_error_frame:
                continue
            try:
                frame, node_id = codec.split_id(message.arbitration_id, message.is_extended_id)
            except UnknownFrameId:
                continue
            if frame is Frame.COMMAND:
                last[node_id] = codec.decode(message.arbitration_id, bytes(message.data))

    listener = threading.Thread(target=listen, daemon=True)
    listener.start()
    try:
        time.sleep(0.2)
        os.kill(controller.popen.pid, sig)
        controller.popen.wait(timeout=10.0)
        time.sleep(0.3)
    finally:
        done.set()
        listener.join(timeout=2.0)
        spy.shutdown()
    assert controller.popen.returncode == 0, controller.output()[-2000:]
    assert "Traceback" not in controller.output()
    assert "commanded 6 modules to hold before exit" in controller.output()
    assert sorted(last) == [1, 2, 3, 4, 5, 6], last
    held = last[2]  # the shoulder
    assert held.signals["mode"] == ModuleState.MODE_POSITION
    assert abs(held.signals["position_setpoint"] - shoulder.position) < 0.01
    for node_id in (1, 3, 4, 5, 6):  # OFF, brake on
        assert last[node_id].signals["mode"] == ModuleState.MODE_OFF
    assert sim.alive()
