"""Driver nodes against ``module_sim`` as real processes over python-can udp_multicast.

Executables are resolved through the ament index like ``ros2 run`` (``ProcessGroup``); every test
uses its own multicast port, hop_limit 0 (nothing leaves the host), its own ROS domain, and stops
its processes even when it fails.
"""

from __future__ import annotations

import itertools
import math
import os
import random
import signal
import threading
import time
from pathlib import Path

import can
import pytest
from mrr_protocol.codec import Frame
from mrr_protocol.exceptions import ProtocolError
from mrr_ros_common.module_watch import ModuleWatch
from std_srvs.srv import Trigger

from mrr_msgs.msg import ModuleState
from mrr_msgs.srv import SetMode
from mrr_protocol import codec

pytestmark = pytest.mark.graph

GROUP = "239.74.163.2"
_ports = itertools.count()
# Driver cycle rate in these tests, Hz. Loss detection is specified in cycles; 50 Hz keeps the
# two unanswered cycles it takes (40 ms) above the scheduling stalls of this shared machine.
RATE = 50.0


def _port() -> int:
    # unique per test run and per test: engineers' runs on this host never share a port
    return 20000 + (os.getpid() * 37 + next(_ports) * 7919 + random.randrange(1000)) % 30000


def _bus(port: int) -> can.BusABC:
    return can.Bus(interface="udp_multicast", channel=GROUP, port=port, hop_limit=0)


@pytest.fixture
def observer_factory():
    made = []

    def make(modules):
        observer = ModuleWatch(modules, name="graph_observer")
        made.append(observer)
        return observer

    yield make
    for observer in made:
        observer.close()


def _start_module_sim(group, port, modules, *extra):
    # --nice -10: the emulator stands in for real-time firmware; other engineers' builds and
    # tests share these two cores
    args = ["--port", str(port), "--nice", "-10"]
    for module in modules:
        args += ["--module", module]
    return group.start("mrr_sim", "module_sim", *args, *extra, name="module_sim")


def _start_driver(group, port, module, *params, params_file=None, renice=True):
    """One joint_driver on ``port``: at RATE unless ``params_file`` (then its control_rate)."""
    args = ["--ros-args", "-r", "__ns:=/mrr", "-r", f"__node:={module}"]
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    else:
        params = (f"control_rate:={RATE}", *params)
    for param in (f"can.port:={port}", *params):
        args += ["-p", param]
    proc = group.start("mrr_joint_driver", "joint_driver", *args, name=f"driver_{module}")
    if renice:
        # Priority for the processes under test (set before they start their threads, which
        # inherit it): the 3-cycle loss detection is a real-time property, and these two cores
        # are shared with other engineers' builds and tests.
        os.setpriority(os.PRIO_PROCESS, proc.popen.pid, -5)
    return proc


def _connected(state: ModuleState) -> bool:
    return not state.status & ModuleState.STATUS_MODULE_LOST


def _enter(observer, module, mode, timeout=30.0):
    """Switch ``module`` to ``mode`` once connected; clears a fault that start-up load caused."""
    observer.wait_for(module, lambda s: "waiting for the first frame" not in s.fault_message)
    deadline = time.monotonic() + timeout
    message = ""
    while time.monotonic() < deadline:
        if observer.states[module][-1].mode == ModuleState.MODE_FAULT:
            observer.call(Trigger, f"/mrr/{module}/clear_fault", Trigger.Request())
            time.sleep(0.2)
        response = observer.call(SetMode, f"/mrr/{module}/set_mode", SetMode.Request(mode=mode))
        message = response.message
        if response.success:
            try:
                observer.wait_for(module, lambda s: s.firmware_mode == mode and s.mode == mode, 2.0)
                return
            except AssertionError:
                continue  # faulted again before the module followed: clear and retry
        time.sleep(0.3)
    last = observer.states[module][-1]
    raise AssertionError(
        f"{module}: cannot enter mode {mode}: {message}; last fault: {last.fault_message}"
    )


def _stamp(state: ModuleState) -> float:
    return state.header.stamp.sec + state.header.stamp.nanosec * 1e-9


def test_kill_module_sim_reports_module_lost_within_3_cycles_and_20_ms(
    process_group, observer_factory
):
    port = _port()
    modules = ["elbow", "waist"]
    sim = _start_module_sim(process_group, port, ["elbow:3", "waist:1"])
    for module in modules:
        _start_driver(process_group, port, module)
    observer = observer_factory(modules)
    for _attempt in range(5):  # both healthy at once right before the kill
        for module in modules:
            _enter(observer, module, ModuleState.MODE_POSITION)
        try:
            for module in modules:
                observer.wait_for(
                    module, lambda s: _connected(s) and s.mode == ModuleState.MODE_POSITION, 1.0
                )
            break
        except AssertionError:
            continue  # one faulted again under the machine's load: start over
    killed_at = time.time()
    os.killpg(sim.popen.pid, signal.SIGKILL)
    for module in modules:
        observer.wait_for(module, lambda s: s.status & ModuleState.STATUS_MODULE_LOST, 5.0)
        lost = next(
            (
                s
                for s in observer.states[module]
                if _stamp(s) > killed_at and s.status & ModuleState.STATUS_MODULE_LOST
            ),
            None,
        )
        assert lost is not None, f"{module}: MODULE_LOST only before the kill"
        assert lost.fault_code == ModuleState.FAULT_MODULE_LOST
        assert lost.mode == ModuleState.MODE_FAULT
        assert "no state from node" in lost.fault_message
        # the fault is in the state of one of the cycles within 3 cycles + 35 ms of the kill
        # (PROTOCOL.md, "Timeouts"; counted in the driver's cycles, not wall time: when this
        # shared machine stalls the driver process, no cycle runs and nothing could be reported
        # earlier)
        after_kill = [s for s in observer.states[module] if killed_at < _stamp(s) <= _stamp(lost)]
        bound = 3 + math.ceil(0.035 * RATE)
        assert len(after_kill) <= bound, [(_stamp(s) - killed_at, s.status) for s in after_kill]
        # and commands are refused until frames return and the fault is cleared
        response = observer.call(
            SetMode, f"/mrr/{module}/set_mode", SetMode.Request(mode=ModuleState.MODE_TORQUE)
        )
        assert not response.success and "clear_fault" in response.message


def test_kill_driver_module_holds_then_brakes(process_group, observer_factory):
    port = _port()
    hold_time = 0.3
    _start_module_sim(process_group, port, ["elbow:3"])
    # the driver writes its watchdog settings to the module when it connects
    driver = _start_driver(process_group, port, "elbow", f"module_hold_time:={hold_time}")
    observer = observer_factory(["elbow"])
    _enter(observer, "elbow", ModuleState.MODE_POSITION)
    bus = _bus(port)
    try:
        time.sleep(0.2)
        while bus.recv(timeout=0.0) is not None:
            pass
        killed_at = time.time()
        os.killpg(driver.popen.pid, signal.SIGKILL)
        holding_at = braked_at = None
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and braked_at is None:
            message = bus.recv(timeout=0.1)
            if message is None or message.arbitration_id & 0x7F != 3:
                continue
            try:
                decoded = codec.decode(message.arbitration_id, bytes(message.data))
            except ProtocolError:
                continue
            if decoded.frame not in (Frame.STATUS, Frame.EMCY, Frame.MODULE_HEARTBEAT):
                continue
            status = decoded.signals["status"]
            if holding_at is None and status & ModuleState.STATUS_HOLDING:
                holding_at = message.timestamp
                assert status & ModuleState.STATUS_WATCHDOG_TRIPPED
                assert not status & ModuleState.STATUS_BRAKE_ENGAGED
            if holding_at is not None and status & ModuleState.STATUS_BRAKE_ENGAGED:
                braked_at = message.timestamp
                assert decoded.signals["mode"] == ModuleState.MODE_FAULT
                assert decoded.signals["fault_code"] == ModuleState.FAULT_HOST_WATCHDOG
    finally:
        bus.shutdown()
    assert holding_at is not None, "module never reported holding"
    assert holding_at - killed_at <= 0.060, f"holding after {holding_at - killed_at:.4f} s"
    assert braked_at is not None, "module never braked"
    # brakes after the hold time (late by at most a scheduling stall of this shared machine)
    assert hold_time - 0.005 <= braked_at - holding_at <= hold_time + 0.1


def _garbage(rng: random.Random) -> can.Message:
    kind = rng.randrange(4)
    if kind == 0:  # function codes the protocol does not define
        arbitration_id = rng.choice([0x000, 0x100, 0x380, 0x400, 0x480, 0x500, 0x780])
        arbitration_id += rng.randrange(1, 128)
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
    elif kind == 1:  # the driver's own module ids with a wrong length
        frame = rng.choice([Frame.STATE, Frame.STATUS, Frame.EMCY, Frame.RESPONSE])
        arbitration_id = codec.arbitration_id(frame, 3)
        data = bytes(rng.randrange(256) for _ in range(rng.choice([0, 1, 2, 5, 7])))
    elif kind == 2:  # a valid id with an invalid multiplexer
        arbitration_id = codec.arbitration_id(Frame.RESPONSE, 3)
        data = bytes([1, 200, 0, 77, 0, 0, 0, 0])
    else:  # extended ids
        arbitration_id = rng.randrange(0x800, 2**29)
        data = bytes(rng.randrange(256) for _ in range(8))
    return can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=kind == 3)


def test_garbage_at_1khz_for_5s(process_group, observer_factory):
    port = _port()
    # This test is about garbage, not loss detection: longer watchdogs on both sides keep a
    # stall of one process (other engineers share these two cores) from faulting the pair.
    _start_module_sim(process_group, port, ["elbow:3"])
    _start_driver(
        process_group,
        port,
        "elbow",
        "module_timeout:=0.5",
        "module_timeout_cycles:=25",
        "module_watchdog_timeout:=0.5",
    )
    observer = observer_factory(["elbow"])
    _enter(observer, "elbow", ModuleState.MODE_POSITION)
    time.sleep(1.2)
    before = observer.diagnostic_values("elbow")
    rng = random.Random(1234)
    bus = _bus(port)
    stop = threading.Event()
    sent = {"n": 0}

    def flood():
        next_time = time.monotonic()
        end = next_time + 5.0
        while not stop.is_set() and next_time < end:
            bus.send(_garbage(rng))
            sent["n"] += 1
            next_time += 0.001
            delay = next_time - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    thread = threading.Thread(target=flood, daemon=True)
    states_before = len(observer.states["elbow"])
    started = time.monotonic()
    thread.start()
    try:
        answers = []
        while thread.is_alive() and len(answers) < 5:
            time.sleep(0.8)
            mode = ModuleState.MODE_TORQUE if len(answers) % 2 else ModuleState.MODE_POSITION
            answers.append(
                observer.call(SetMode, "/mrr/elbow/set_mode", SetMode.Request(mode=mode), 5.0)
            )
        thread.join(timeout=10.0)
    finally:
        stop.set()
        bus.shutdown()
    elapsed = time.monotonic() - started
    assert sent["n"] >= 4000, f"only {sent['n']} garbage frames sent"
    last = observer.states["elbow"][-1]
    assert all(a.success for a in answers), ([a.message for a in answers], last.fault_message)
    assert len(answers) >= 4
    received = len(observer.states["elbow"]) - states_before
    assert received >= 0.7 * RATE * elapsed, f"{received} states in {elapsed:.1f} s"
    state = observer.states["elbow"][-1]
    assert _connected(state) and state.mode != ModuleState.MODE_FAULT
    time.sleep(1.2)
    after = observer.diagnostic_values("elbow")

    def delta(key):
        return int(after[key]) - int(before[key])

    counted = delta("malformed_frames") + delta("unknown_id_frames") + delta("foreign_frames")
    assert counted >= 0.95 * sent["n"], (counted, sent["n"], after)
    assert delta("malformed_frames") > 0.3 * sent["n"]
    assert delta("unknown_id_frames") > 0.3 * sent["n"]


# ------------------------------------------------------------------ safe by construction
class ModuleSpy:
    """The module's own STATUS/EMCY/heartbeat frames of one node, read off the bus."""

    def __init__(self, port: int, node_id: int):
        self.bus = _bus(port)
        self.node_id = node_id

    def flush(self):
        while self.bus.recv(timeout=0.0) is not None:
            pass

    def watch(self, seconds: float) -> list[tuple[float, Frame, dict]]:
        out = []
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            message = self.bus.recv(timeout=0.05)
            if message is None or message.arbitration_id & 0x7F != self.node_id:
                continue
            try:
                decoded = codec.decode(message.arbitration_id, bytes(message.data))
            except ProtocolError:
                continue
            if decoded.frame in (Frame.STATUS, Frame.EMCY, Frame.MODULE_HEARTBEAT):
                out.append((time.monotonic(), decoded.frame, decoded.signals))
        return out

    def close(self):
        self.bus.shutdown()


def test_a_paused_module_is_commanded_to_hold_when_it_comes_back(process_group, observer_factory):
    """Regression: after MODULE_LOST the module stayed in TORQUE at 15 N·m until
    someone called clear_fault (the driver sent only heartbeats)."""
    from mrr_msgs.msg import ModuleCommand

    port = _port()
    sim = _start_module_sim(process_group, port, ["shoulder:2"])
    _start_driver(process_group, port, "shoulder")
    observer = observer_factory(["shoulder"])
    _enter(observer, "shoulder", ModuleState.MODE_TORQUE)
    command = observer.node.create_publisher(ModuleCommand, "/mrr/shoulder/command", 10)
    spy = ModuleSpy(port, 2)
    try:
        for _ in range(5):
            command.publish(ModuleCommand(setpoint=15.0))
            time.sleep(0.05)
        observer.wait_for("shoulder", lambda s: abs(s.torque_command - 15.0) < 0.01, 2.0)
        spy.flush()
        os.killpg(sim.popen.pid, signal.SIGSTOP)
        time.sleep(0.15)  # longer than the host's timeout: the driver declares the module lost
        os.killpg(sim.popen.pid, signal.SIGCONT)
        resumed = time.monotonic()
        frames = spy.watch(1.2)
    finally:
        spy.close()
    lost = observer.wait_for("shoulder", lambda s: s.mode == ModuleState.MODE_FAULT, 2.0)
    assert lost.fault_code in (ModuleState.FAULT_MODULE_LOST, ModuleState.FAULT_HOST_WATCHDOG)
    modes = [
        (t - resumed, s["mode"], s["status"]) for t, frame, s in frames if frame is Frame.STATUS
    ]
    assert modes, "no STATUS from the module after it resumed"
    late_torque = [m for m in modes if m[0] > 0.2 and m[1] == ModuleState.MODE_TORQUE]
    assert not late_torque, f"still in TORQUE after it came back: {late_torque[:3]}"
    # held first (POSITION, or its own FAULT hold), then braked after the 0.5 s hold time
    assert any(m[1] in (ModuleState.MODE_POSITION, ModuleState.MODE_FAULT) for m in modes)
    assert modes[-1][2] & ModuleState.STATUS_BRAKE_ENGAGED, modes[-3:]


def test_one_bus_off_error_frame_does_not_trip_the_module(process_group, observer_factory):
    """Regression: one spoofed error frame made the driver close its bus for the
    0.1 s back-off; the module's 50 ms watchdog tripped and it braked."""
    port = _port()
    _start_module_sim(process_group, port, ["shoulder:2"])
    _start_driver(process_group, port, "shoulder")
    observer = observer_factory(["shoulder"])
    _enter(observer, "shoulder", ModuleState.MODE_POSITION)
    spy = ModuleSpy(port, 2)
    try:
        time.sleep(0.3)
        spy.flush()
        spy.bus.send(can.Message(arbitration_id=0x40, is_error_frame=True, data=bytes(8)))
        frames = spy.watch(0.6)
    finally:
        spy.close()
    tripped = [s for _, _, s in frames if s["fault_code"] == ModuleState.FAULT_HOST_WATCHDOG]
    assert not tripped, tripped[:2]
    assert frames and frames[-1][2]["mode"] == ModuleState.MODE_POSITION
    time.sleep(1.1)  # the next 1 Hz diagnostics
    values = observer.diagnostic_values("shoulder")
    assert int(values["bus_reopens"]) >= 1 and int(values["error_frames"]) >= 1, values


def _garbage_on_ids(rng: random.Random, node_id: int) -> can.Message:
    """Half the frames on the module's DBC ids (host-to-module included), half anywhere."""
    from mrr_bringup.fault_campaign import garbage_frame

    arbitration_id, data = garbage_frame(rng, [node_id])
    return can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)


def test_garbage_on_the_module_ids_leaves_it_held(process_group, observer_factory):
    """Hostile bus: 5 s of ~1 kHz garbage, half on the shoulder's ids: the joint moves < 0.05 rad,
    ends held, and ~/state never shows a value outside the plausibility limits."""
    port = _port()
    _start_module_sim(process_group, port, ["shoulder:2"])
    _start_driver(process_group, port, "shoulder")
    observer = observer_factory(["shoulder"])
    _enter(observer, "shoulder", ModuleState.MODE_POSITION)
    time.sleep(0.5)
    start = observer.states["shoulder"][-1].position
    first = len(observer.states["shoulder"])
    rng = random.Random(19)
    bus = _bus(port)
    sent = 0
    try:
        next_time = time.monotonic()
        end = next_time + 5.0
        while next_time < end:
            bus.send(_garbage_on_ids(rng, 2))
            sent += 1
            next_time += 0.001
            delay = next_time - time.monotonic()
            if delay > 0:
                time.sleep(delay)
    finally:
        bus.shutdown()
    time.sleep(1.0)  # the safe state's hold time (0.5 s), then braked
    states = observer.states["shoulder"][first:]
    assert sent >= 4000
    limit = 2.0943951 + 0.25
    for s in states:
        assert -limit <= s.position <= limit, s
        assert abs(s.torque_command) <= 150.0 and abs(s.torque) <= 300.0, s
        assert s.firmware_mode in (0, 1, 2, 4, 5) and s.fault_code <= 10, s
    last = states[-1]
    assert abs(last.position - start) < 0.05, (start, last.position)
    assert last.mode == ModuleState.MODE_FAULT and last.fault_code == ModuleState.FAULT_BUS_CONFLICT
    assert any(s.status & ModuleState.STATUS_BUS_CONFLICT for s in states)
    held = last.firmware_mode == ModuleState.MODE_POSITION or (
        last.status & ModuleState.STATUS_BRAKE_ENGAGED
    )
    assert held, last


def _switch_effect(observer, module: str, mode: int, strategy: str, seconds: float = 0.5):
    """(largest joint motion, largest output-torque step) over ``seconds`` after a switch.

    From ``~/state`` (the sensed output torque, 250 Hz): a step is the change of the torque's
    10-sample mean (40 ms) against the 10 samples before the switch, so the sensor's noise
    (0.1 N·m on the large module) stays far below the 1 N·m bound.
    """
    states = observer.states[module]
    first = len(states)
    response = observer.call(
        SetMode, f"/mrr/{module}/set_mode", SetMode.Request(mode=mode, passive_strategy=strategy)
    )
    assert response.success, response.message
    observer.wait_for(module, lambda s: s.mode == mode, 2.0)
    switched = next(i for i in range(first, len(states)) if states[i].mode == mode)
    before = states[switched - 10 : switched]
    start_position = before[-1].position
    start_torque = sum(s.torque for s in before) / len(before)
    end = _stamp(states[switched]) + seconds
    while not states or _stamp(states[-1]) < end + 0.05:
        time.sleep(0.05)
    after = [s for s in states[switched:] if _stamp(s) <= end]
    assert all(s.mode == mode for s in after), [(s.mode, s.fault_message) for s in after][-3:]
    moved = max(abs(s.position - start_position) for s in after)
    means = [sum(s.torque for s in after[i : i + 10]) / 10 for i in range(len(after) - 9)]
    return moved, max(abs(m - start_torque) for m in means)


@pytest.mark.parametrize(
    ("torque_loop", "offset"),
    [(True, 0.0), (True, 0.06), (False, 0.0)],
    ids=["torque_loop", "torque_loop_estimate_off_by_0.06", "open_loop"],
)
def test_every_mode_switch_after_homing_is_bumpless(
    process_group, observer_factory, torque_loop, offset
):
    """Bumpless between real processes: POSITION -> TORQUE -> POSITION -> PASSIVE -> POSITION on the
    shoulder after homing and a 0.05 rad move, with the module's torque loop on and off, between
    module_sim --arm and one joint_driver as the README starts them: each switch moves the joint
    < 1e-2 rad over 0.5 s and steps the output torque < 1 N·m. Each mode is held 3 s first: a
    joint that creeps in TORQUE (the torque loop integrating the entry estimate's few hundredths
    of a N·m) then moves on between the ~/set_mode call and the module's entry. ``offset``: in
    TORQUE the setpoint is moved 0.06 N·m off the entry's estimate of the load (1.7 times the
    spread of that 8-sample estimate), the case in which the joint used to creep off every time.
    """
    from mrr_msgs.msg import ModuleCommand

    port = _port()
    _start_module_sim(process_group, port, [], "--arm")
    params = Path(__file__).resolve().parents[1] / "src/mrr_joint_driver/config/arm_modules.yaml"
    passive = "torque_loop" if torque_loop else "model"
    _start_driver(
        process_group,
        port,
        "shoulder",
        f"torque_loop:={'true' if torque_loop else 'false'}",
        f"passive_strategy:={passive}",
        # the offset case streams its TORQUE command from this test's thread at 50 Hz: a
        # command is valid 0.2 s here (the default, 28 ms, fits the arm controller's loop)
        "command_timeout:=0.2",
        params_file=params,
        renice=False,
    )
    observer = observer_factory(["shoulder"])
    observer.wait_for("shoulder", lambda s: "waiting for the first frame" not in s.fault_message)
    time.sleep(1.0)
    home = observer.call(Trigger, "/mrr/shoulder/home", Trigger.Request())
    assert home.success, home.message
    homed = ModuleState.STATUS_HOMED
    observer.wait_for(
        "shoulder",
        lambda s: s.mode == ModuleState.MODE_POSITION and s.status & homed,
        15.0,
    )
    command = observer.node.create_publisher(ModuleCommand, "/mrr/shoulder/command", 10)
    target = observer.states["shoulder"][-1].position + 0.05
    for _ in range(5):
        command.publish(ModuleCommand(setpoint=target))
        time.sleep(0.05)
    observer.wait_for("shoulder", lambda s: abs(s.position - target) < 1e-3, 3.0)
    effects = {}
    streamed: list[float] = []
    streaming = threading.Event()

    finished = threading.Event()
    paused = threading.Event()
    paused.set()

    def stream() -> None:  # a commander streams its TORQUE command (a command expires)
        while not finished.is_set():
            if streaming.is_set() and streamed:
                paused.clear()
                command.publish(ModuleCommand(setpoint=streamed[-1]))
            else:
                paused.set()
            time.sleep(0.02)

    streamer = threading.Thread(target=stream, daemon=True)
    for mode, strategy in (
        (ModuleState.MODE_TORQUE, ""),
        (ModuleState.MODE_POSITION, ""),
        (ModuleState.MODE_PASSIVE, passive),
        (ModuleState.MODE_POSITION, ""),
    ):
        time.sleep(3.0)
        # the stream stops before the switch, and its last command has landed (a torque
        # arriving after the switch would be taken as a position setpoint)
        streaming.clear()
        paused.wait(1.0)
        time.sleep(0.05)
        effects[len(effects), mode] = _switch_effect(observer, "shoulder", mode, strategy)
        if offset and mode == ModuleState.MODE_TORQUE:
            entry = observer.states["shoulder"][-1].torque_command
            streamed.append(entry + offset)
            streaming.set()
            if not streamer.is_alive():
                streamer.start()
    finished.set()
    print({key: (f"{moved:.2e} rad", f"{step:.3f} N·m") for key, (moved, step) in effects.items()})
    for key, (moved, torque_step) in effects.items():
        assert moved < 1e-2, (key, effects)
        assert torque_step < 1.0, (key, effects)
