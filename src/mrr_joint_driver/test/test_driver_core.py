"""Driver core against the emulated firmware over python-can ``virtual`` buses (in-process).

Both sides are stepped with a simulated clock: the firmware at 1 kHz, the driver every
``period``; frames really travel through python-can virtual buses.
"""

from __future__ import annotations

import itertools
import math

import can
import numpy as np
import pytest
from mrr_joint_driver.driver_core import (
    STATUS_BUS_CONFLICT,
    STATUS_MODULE_LOST,
    STATUS_SETPOINT_CLAMPED,
    Backoff,
    DriverConfig,
    DriverCore,
)
from mrr_joint_driver.exceptions import ConfigError
from mrr_model.modules import module_class
from mrr_protocol.bus_timing import worst_case_frame_bits
from mrr_protocol.codec import FaultCode, Frame, Mode, Request
from mrr_protocol.exceptions import ProtocolError
from mrr_sim.joint_friction import JointFriction, module_friction
from mrr_sim.joint_plant import JointPlant
from mrr_sim.module_firmware import Flag, ModuleFirmware, firmware_config

from mrr_protocol import codec

NODE = 3
_channels = itertools.count()


class Bench:
    """Driver core + firmware + plant on a shared virtual bus, simulated time."""

    def __init__(self, rate=250.0, module_type="mrr2", friction=True, driver=None, **fw_overrides):
        channel = f"test_driver_core_{next(_channels)}"
        self.host_bus = can.Bus(interface="virtual", channel=channel)
        self.module_bus = can.Bus(interface="virtual", channel=channel)
        self.spy_bus = can.Bus(interface="virtual", channel=channel)
        rating = module_class(module_type).rated_torque
        self.core = DriverCore(
            DriverConfig("elbow", NODE, rating, -2.0, 2.0, control_rate=rate, **(driver or {})),
            module_class(module_type).nominal_friction,
        )
        self.fw = ModuleFirmware(
            firmware_config(module_type, NODE, **fw_overrides), np.random.default_rng(3)
        )
        fr = JointFriction(module_friction(module_type)) if friction else None
        self.plant = JointPlant(0.05, 0.3, fr)
        self.t = 0.0
        self.ticks_per_cycle = round(1000.0 / rate)
        self.tick = 0
        self.states = []
        self.module_running = True

    def close(self):
        for bus in (self.host_bus, self.module_bus, self.spy_bus):
            bus.shutdown()

    def _module_rx(self):
        while (message := self.module_bus.recv(timeout=0.0)) is not None:
            if self.module_running:
                self.fw.receive(message.arbitration_id, bytes(message.data), self.t)
        self._module_tx()

    def _module_tx(self):
        for arbitration_id, data in self.fw.drain():
            self.module_bus.send(
                can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
            )

    def _host_rx(self):
        while (message := self.host_bus.recv(timeout=0.0)) is not None:
            self.core.on_frame(
                message.arbitration_id,
                bytes(message.data),
                self.t,
                is_extended_id=message.is_extended_id,
                is_error_frame=message.is_error_frame,
            )

    def host_send(self, frames):
        for arbitration_id, data in frames:
            self.host_bus.send(
                can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
            )
        self._module_rx()
        self._host_rx()

    def run(self, duration, each_cycle=None):
        for _ in range(round(duration * 1000)):
            if self.tick % self.ticks_per_cycle == 0:
                self._host_rx()
                if each_cycle is not None:
                    each_cycle()
                self.host_send(self.core.cycle(self.t))
                self.states.append(self.core.state())
            if self.module_running:
                actuation = self.fw.control(self.t, self.plant.measure())
                self.plant.apply(actuation.motor_torque, actuation.brake_engaged)
                self._module_tx()
            self.plant.step(0.001)
            self.t += 0.001
            self.tick += 1

    def spy(self):
        out = []
        while (message := self.spy_bus.recv(timeout=0.0)) is not None:
            out.append(message)
        return out

    def request(self, request, argument=0, wait=0.2):
        token, frames, message = self.core.start_request(request, self.t, argument)
        assert token is not None, message
        self.host_send(frames)
        result = None
        for _ in range(int(wait * 1000)):
            self.run(0.001)
            result = self.core.poll_request(token, self.t)
            if result is not None:
                return result
        return self.core.poll_request(token, self.t + 10)


@pytest.fixture
def bench():
    b = Bench()
    yield b
    b.close()


def test_waits_for_module_then_connects(bench):
    state = bench.core.state()
    assert state.status & STATUS_MODULE_LOST
    assert "waiting" in state.fault_message
    assert bench.core.command(0.1, 0.0)[0] is False
    bench.run(0.05)
    state = bench.core.state()
    assert not state.status & STATUS_MODULE_LOST
    assert state.mode == Mode.OFF
    assert state.firmware_mode == Mode.OFF
    assert state.fault_message == ""
    assert bench.core.counters.state_frames >= 10


def test_position_mode_holds_then_tracks_and_clamps(bench):
    bench.plant.position = 0.3
    bench.run(0.05)
    ok, message = bench.core.set_mode(Mode.POSITION)
    assert ok, message
    assert bench.core.setpoint == pytest.approx(0.3, abs=1e-4)  # holds the measured position
    bench.run(0.3)
    assert bench.fw.mode == Mode.POSITION
    assert bench.plant.position == pytest.approx(0.3, abs=2e-3)
    assert bench.core.command(0.8, 0.0) == (True, "")
    bench.run(1.5)
    assert bench.core.state().position == pytest.approx(0.8, abs=3e-3)
    accepted, reason = bench.core.command(5.0, 0.0)
    assert accepted and "clamped" in reason
    assert bench.core.setpoint == 2.0
    bench.run(0.02)
    assert bench.core.state().status & STATUS_SETPOINT_CLAMPED
    assert bench.core.counters.clamped_setpoints == 1


def _sent_commands(bench):
    out = []
    for message in bench.spy():
        try:
            decoded = codec.decode(message.arbitration_id, bytes(message.data))
        except ProtocolError:
            continue
        if decoded.frame is Frame.COMMAND:
            out.append(decoded.signals)
    return out


def test_torque_never_sent_beyond_rating_and_nonfinite_dropped(bench):
    bench.run(0.05)
    assert bench.core.set_mode(Mode.TORQUE)[0]
    bench.spy()
    for setpoint, feedforward in [(100.0, 0.0), (-30.0, -30.0), (10.0, 500.0), (0.0, -1e9)]:
        assert bench.core.command(setpoint, feedforward)[0]
        bench.run(0.02)
    for bad in (math.nan, math.inf, -math.inf):
        accepted, reason = bench.core.command(bad, 0.0)
        assert not accepted and "non-finite" in reason
    assert bench.core.command(1.0, math.nan)[0] is False
    assert bench.core.counters.nonfinite_setpoints == 4
    commands = _sent_commands(bench)
    assert commands
    for command in commands:
        assert command["mode"] == Mode.TORQUE
        assert abs(command["torque_setpoint"] + command["feedforward_torque"]) <= 40.0 + 0.011
    assert bench.core.counters.clamped_setpoints == 4
    assert abs(bench.fw.motor_torque) <= 40.0


def test_unknown_mode_and_refusals(bench):
    bench.run(0.05)
    ok, message = bench.core.set_mode(7)
    assert not ok and "unknown mode 7" in message
    ok, message = bench.core.set_mode(Mode.HOMING)
    assert not ok and "unknown mode 4" in message
    ok, message = bench.core.set_mode(Mode.PASSIVE, strategy="magic")
    assert not ok and "magic" in message
    bench.fw.inject_fault()
    bench.run(0.02)
    assert bench.core.mode is Mode.FAULT
    ok, message = bench.core.set_mode(Mode.POSITION)
    assert not ok and "clear_fault" in message
    assert bench.core.state().fault_code == FaultCode.INJECTED
    assert bench.request(Request.CLEAR_FAULT)[0]
    bench.run(0.02)
    assert bench.core.mode is Mode.OFF
    assert bench.core.set_mode(Mode.POSITION)[0]


def _switch_steps(bench, to_mode, **kwargs):
    """(torque step, position step beyond the motion) across a switch to ``to_mode``."""
    before = bench.states[-3:]
    ok, message = bench.core.set_mode(to_mode, **kwargs)
    assert ok, message
    bench.run(0.008)
    after = bench.states[-2:]
    q = [s.position for s in (*before, *after)]
    tau = [s.torque for s in (*before, *after)]
    # steps at the switch vs the steps just before it
    position_step = abs((q[3] - q[2]) - (q[2] - q[1]))
    torque_step = abs(tau[3] - tau[2])
    return torque_step, position_step


def test_mode_switches_while_moving_are_bumpless():
    bench = Bench(module_type="mrr2")
    try:
        bench.run(0.05)
        assert bench.core.set_mode(Mode.POSITION)[0]
        bench.core.command(1.5, 0.0)
        bench.run(0.5)
        assert abs(bench.plant.velocity) > 0.5
        steps = [_switch_steps(bench, Mode.TORQUE)]
        assert abs(bench.plant.velocity) > 0.1
        bench.core.command(bench.core.setpoint, 0.0)
        steps.append(_switch_steps(bench, Mode.POSITION))
        bench.core.command(-1.0, 0.0)
        bench.run(0.6)
        assert abs(bench.plant.velocity) > 0.5
        steps.append(_switch_steps(bench, Mode.PASSIVE, strategy="model"))
        steps.append(_switch_steps(bench, Mode.POSITION))
        for torque_step, position_step in steps:
            assert torque_step <= 1.0
            assert position_step <= 1e-3
        assert bench.fw.mode == Mode.POSITION
    finally:
        bench.close()


def test_passive_runs_on_torque_mode_with_feedforward(bench):
    bench.run(0.05)
    assert bench.core.set_mode(Mode.PASSIVE, strategy="trend", trend=1)[0]
    bench.core.command(0.0, 5.0)
    bench.run(0.3)
    state = bench.core.state()
    assert state.mode == Mode.PASSIVE
    assert state.firmware_mode == Mode.TORQUE
    assert state.passive_strategy == "trend"
    assert bench.core.passive.trend == 1
    assert abs(state.torque_command) <= 40.0
    assert state.torque_command > 5.0  # feed-forward plus a positive constant part (trend +1)


def _torque_run(
    assist: bool,
    command: float,
    seconds: float = 0.5,
    feedforward: float = 0.0,
    torque_loop: bool = False,
) -> tuple[float, float]:
    """Position moved by a TORQUE ``command`` held for ``seconds`` (truth friction on)."""
    bench = Bench(driver={"torque_friction_assist": assist, "torque_loop": torque_loop})
    try:
        bench.run(0.05)
        start = bench.plant.position
        assert bench.core.set_mode(Mode.TORQUE)[0]
        # a commander streams its command every cycle (a TORQUE command expires)
        bench.run(seconds, each_cycle=lambda: bench.core.command(command, feedforward))
        assert bench.core.state().mode == Mode.TORQUE
        return bench.plant.position - start, bench.core.state().torque_command
    finally:
        bench.close()


def test_torque_friction_assist_lets_a_command_below_breakaway_move_the_joint():
    coulomb = module_class("mrr2").nominal_friction.direction(1).coulomb
    command = 0.5 * coulomb  # below the drive's breakaway: friction alone holds the joint
    moved_without, sent_without = _torque_run(False, command)
    moved_with, sent_with = _torque_run(True, command)
    assert abs(moved_without) < 1e-3
    assert sent_without == pytest.approx(command)
    assert moved_with > 0.05  # it moves, in the commanded direction
    assert sent_with > command  # the command went out with the assist added
    moved_back, _ = _torque_run(True, -command)
    assert moved_back < -0.05


def test_torque_friction_assist_treats_setpoint_and_feedforward_alike():
    coulomb = module_class("mrr2").nominal_friction.direction(1).coulomb
    # The wanted torque is setpoint + feed-forward: a feed-forward alone moves the joint too
    # (on the arm the feed-forward balances gravity, and the link sees only what is left).
    moved, sent = _torque_run(True, 0.0, feedforward=0.5 * coulomb)
    assert moved > 0.05
    assert sent > 0.5 * coulomb


def test_torque_friction_assist_never_moves_the_joint_by_itself():
    moved, sent = _torque_run(True, 0.0)
    assert abs(moved) < 1e-3
    assert abs(sent) < 1.0  # at most the compensator's answer to the sensor's noise
    # A small command is obeyed as on a friction-free joint (torque control), in its sense.
    moved, _ = _torque_run(True, 1.0)
    assert moved > 1e-3


def test_torque_loop_moves_the_joint_below_breakaway_and_only_in_torque_frames():
    coulomb = module_class("mrr2").nominal_friction.direction(1).coulomb
    command = 0.5 * coulomb  # open loop, friction alone holds the joint
    # 0.3 s: the loop accelerates the joint into its hard limit within 0.5 s
    moved, sent = _torque_run(False, command, 0.3, torque_loop=True)
    assert moved > 0.05  # the module's torque loop drove the friction on top of it
    assert sent == pytest.approx(command)  # the host sent the command as it is
    moved_back, _ = _torque_run(False, -command, 0.3, torque_loop=True)
    assert moved_back < -0.05
    still, _ = _torque_run(False, 0.0, torque_loop=True)
    assert abs(still) < 1e-3  # zero wanted torque: the loop holds the output torque at zero


def test_torque_loop_flag_is_sent_in_torque_and_never_in_passive():
    bench = Bench(driver={"torque_loop": True})
    try:
        bench.run(0.05)
        flags = {}
        for mode, strategy in (
            (Mode.TORQUE, ""),
            (Mode.PASSIVE, "model"),
            (Mode.TORQUE, ""),
            (Mode.PASSIVE, "torque_loop"),
        ):
            assert bench.core.set_mode(mode, strategy)[0]
            bench.spy()
            bench.run(0.02)
            commands = [
                codec.decode(m.arbitration_id, bytes(m.data))
                for m in bench.spy()
                if codec.split_id(m.arbitration_id)[0] is Frame.COMMAND
            ]
            assert commands
            flags[mode, strategy] = {
                (c.signals["torque_loop"], c.signals["rest_leak"]) for c in commands
            }
        # TORQUE: the loop without the rest leak; PASSIVE: the host's model, or the loop with
        # the leak (a released joint comes to rest)
        assert flags == {
            (Mode.TORQUE, ""): {(1, 0)},
            (Mode.PASSIVE, "model"): {(0, 0)},
            (Mode.PASSIVE, "torque_loop"): {(1, 1)},
        }
        assert bench.core.state().passive_strategy == "torque_loop"
        assert bench.core.diagnostics(bench.t)[2]["torque_loop"] == "output torque sensor"
    finally:
        bench.close()


def test_torque_loop_and_friction_assist_exclude_each_other():
    with pytest.raises(ConfigError, match="torque_friction_assist"):
        DriverConfig("elbow", 3, 40.0, -2.0, 2.0, torque_loop=True, torque_friction_assist=True)
    with pytest.raises(ConfigError, match="passive_strategy"):
        DriverConfig("elbow", 3, 40.0, -2.0, 2.0, passive_strategy="torque_loop")


def test_passive_torque_loop_is_refused_without_the_module_loop(bench):
    bench.run(0.05)
    ok, message = bench.core.set_mode(Mode.PASSIVE, "torque_loop")
    assert not ok and "torque_loop" in message and bench.core.mode is not Mode.PASSIVE


def test_module_lost_within_three_cycles_and_recovery(bench):
    bench.run(0.1)
    assert bench.core.set_mode(Mode.POSITION)[0]
    bench.run(0.1)
    bench.module_running = False
    cycles_before = len(bench.states)
    bench.run(0.1)
    lost_at = next(
        i for i, s in enumerate(bench.states[cycles_before:]) if s.status & STATUS_MODULE_LOST
    )
    # within three cycles + 35 ms of the silence (PROTOCOL.md, "Timeouts"): cycle index 10 at
    # 250 Hz is 44 ms after the last answered one
    assert (lost_at + 1) * 0.004 <= 3 * 0.004 + 0.035
    state = bench.states[-1]
    assert state.mode == Mode.FAULT
    assert state.fault_code == FaultCode.MODULE_LOST
    assert "no state from node 3" in state.fault_message
    assert bench.core.command(0.0, 0.0)[0] is False
    token, _, message = bench.core.start_request(Request.CLEAR_FAULT, bench.t)
    assert token is None and "silent" in message
    level, summary, values = bench.core.diagnostics(bench.t)
    assert level == 2 and "module lost" in summary
    assert values["module_lost"] == "1"
    # frames return: still FAULT until cleared (the module's watchdog tripped meanwhile)
    bench.module_running = True
    bench.run(0.1)
    assert bench.core.mode is Mode.FAULT
    assert bench.request(Request.CLEAR_FAULT)[0]
    bench.run(0.02)
    assert bench.core.mode is Mode.OFF
    assert not bench.core.state().status & STATUS_MODULE_LOST
    assert bench.core.set_mode(Mode.TORQUE)[0]


def test_garbage_frames_counted_and_ignored(bench):
    rng = np.random.default_rng(11)
    bench.run(0.05)
    # send garbage through the module-side bus (the host sees it like any bus traffic)
    own_ids = {codec.arbitration_id(f, NODE) for f in codec.Frame}

    def inject():
        for _ in range(4):
            kind = rng.integers(0, 3)
            if kind == 0:  # unknown function code
                arbitration_id = int(rng.choice([0x000, 0x100, 0x380, 0x400, 0x480, 0x780])) + int(
                    rng.integers(1, 128)
                )
                data = bytes(rng.integers(0, 256, size=int(rng.integers(0, 9))).tolist())
            elif kind == 1:  # our ids with the wrong length
                arbitration_id = int(rng.choice(sorted(own_ids)))
                frame, _ = codec.split_id(arbitration_id)
                length = codec.frame_length(frame)
                data = bytes(
                    rng.integers(0, 256, size=(length + int(rng.integers(1, 8))) % 9 or 1).tolist()
                )
                if len(data) == length:
                    data = data[:-1]
            else:  # extended ids
                arbitration_id = int(rng.integers(0, 2**29))
                data = bytes(rng.integers(0, 256, size=8).tolist())
            bench.module_bus.send(
                can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=kind == 2)
            )

    assert bench.core.set_mode(Mode.POSITION)[0]
    cycles = len(bench.states)
    bench.run(0.5, each_cycle=inject)
    c = bench.core.counters
    assert c.unknown_id_frames + c.malformed_frames + c.own_echoes >= 400
    assert c.malformed_frames > 50
    assert c.unknown_id_frames > 100
    assert len(bench.states) - cycles == 125
    assert bench.core.mode is Mode.POSITION
    assert not bench.states[-1].status & STATUS_MODULE_LOST


def test_dropped_and_corrupted_frames_are_counted(bench):
    bench.run(0.05)
    bench.fw.injection.drop_probability = 0.1
    bench.run(0.4)
    c = bench.core.counters
    # every dropped STATE leaves a gap in state_sequence beyond the STATEs received
    assert c.dropped_frames > 0
    assert c.dropped_frames <= bench.fw.counters.tx_dropped
    bench.fw.injection.drop_probability = 0.0
    bench.fw.injection.corrupt_probability = 0.2
    cycles = len(bench.states)
    bench.run(0.4)
    assert c.malformed_frames > 0
    assert len(bench.states) - cycles == 100  # the driver carries on every cycle


def test_bus_load_from_frames_seen(bench):
    bench.run(0.05)
    assert bench.core.set_mode(Mode.POSITION)[0]
    bench.run(1.2)
    load = bench.core.bus_load(bench.t)
    # per cycle: COMMAND (sent) + STATE + STATUS (received), plus heartbeats at 10 Hz
    upper = (250 * 3 * worst_case_frame_bits(8) + 10 * worst_case_frame_bits(3)) / 1e6
    lower = (250 * 3 * (47 + 64)) / 1e6
    assert lower <= load <= upper
    p50, p99 = bench.core.latency_percentiles()
    assert 0.0 <= p50 <= p99 < 0.004
    level, _, values = bench.core.diagnostics(bench.t)
    assert level == 0
    assert float(values["bus_load"]) == pytest.approx(load, abs=1e-3)
    assert float(values["cycle_rate_hz"]) == pytest.approx(250.0, rel=0.01)


def test_homing_service_flow(bench):
    bench.fw.config.home_switch_position = 0.05
    bench.run(0.05)
    ok, message = bench.request(Request.HOME)
    assert ok, message
    assert bench.core.mode is Mode.HOMING
    assert not bench.core.set_mode(Mode.TORQUE)[0]
    token, _, message = bench.core.start_request(Request.HOME, bench.t)
    assert token is None and "HOMING" in message
    bench.run(3.0)
    assert bench.core.mode is Mode.POSITION
    assert bench.core.state().status & 2  # STATUS_HOMED
    assert bench.core.setpoint == pytest.approx(bench.core.state().position, abs=0.01)


def test_brake_requests(bench):
    bench.run(0.05)
    ok, _ = bench.request(Request.SET_BRAKE, 0)
    assert ok
    bench.run(0.01)
    assert not bench.core.state().status & 1
    assert bench.core.set_mode(Mode.POSITION)[0]
    bench.run(0.02)
    ok, message = bench.request(Request.SET_BRAKE, 1)
    assert not ok and "OFF" in message


def test_request_times_out_when_module_silent(bench):
    bench.run(0.05)
    bench.fw.injection.silent = True
    ok, message = bench.request(Request.HOME, wait=0.6)
    assert not ok and "no answer" in message


def test_config_validation():
    with pytest.raises(ConfigError, match="node_id"):
        DriverConfig("elbow", 0, 40.0, -1.0, 1.0)
    with pytest.raises(ConfigError, match="rated_torque"):
        DriverConfig("elbow", 3, 1000.0, -1.0, 1.0)
    with pytest.raises(ConfigError, match="position_min"):
        DriverConfig("elbow", 3, 40.0, 1.0, -1.0)
    with pytest.raises(ConfigError, match="passive_strategy"):
        DriverConfig("elbow", 3, 40.0, -1.0, 1.0, passive_strategy="x")
    # two cycles + 35 ms: a silent module shows within three cycles + 35 ms
    assert DriverConfig("elbow", 3, 40.0, -1.0, 1.0, control_rate=100).effective_module_timeout == (
        pytest.approx(0.055)
    )
    with pytest.raises(ConfigError, match="module_timeout_cycles"):
        DriverConfig("elbow", 3, 40.0, -1.0, 1.0, module_timeout_cycles=0)


def test_a_stalled_host_does_not_blame_the_module(bench):
    bench.run(0.1)
    assert bench.core.set_mode(Mode.POSITION)[0]
    bench.run(0.1)
    # the host process stalls for 100 ms (no cycles), the module is fine but was not asked
    for _ in range(100):
        actuation = bench.fw.control(bench.t, bench.plant.measure())
        bench.plant.apply(actuation.motor_torque, actuation.brake_engaged)
        bench._module_tx()
        bench.plant.step(0.001)
        bench.t += 0.001
    bench.run(0.1)
    assert not any(s.status & STATUS_MODULE_LOST for s in bench.states[-30:])
    assert bench.core.counters.late_cycles >= 1


def test_backoff_grows_and_resets():
    backoff = Backoff(initial=0.1, factor=2.0, maximum=0.5)
    assert [backoff.next_delay() for _ in range(5)] == [0.1, 0.2, 0.4, 0.5, 0.5]
    backoff.reset()
    assert backoff.next_delay() == 0.1


def test_limits_and_watchdog_are_written_to_the_module_on_connect(bench):
    bench.fw.config.watchdog_timeout = 0.3
    bench.run(0.2)
    assert bench.core.config_status == "ok"
    assert bench.fw.config.position_min == pytest.approx(-2.0, abs=1e-6)
    assert bench.fw.config.position_max == pytest.approx(2.0, abs=1e-6)
    assert bench.fw.config.watchdog_timeout == pytest.approx(0.05, abs=1e-6)
    assert bench.fw.config.hold_time == pytest.approx(0.5, abs=1e-6)
    assert bench.core.diagnostics(bench.t)[2]["module_config"] == "ok"


def test_module_rating_below_driver_rating_is_reported():
    bench = Bench(rated_torque=30.0)  # firmware rated 30 N*m, driver configured for 40
    try:
        bench.run(0.2)
        assert "module rating 30 N·m is below" in bench.core.config_status
    finally:
        bench.close()


def test_module_lost_while_off_reconnects_without_a_fault(bench):
    bench.run(0.1)
    assert bench.core.mode is Mode.OFF and bench.core.connected
    bench.module_running = False
    bench.run(0.1)
    state = bench.core.state()
    assert state.status & STATUS_MODULE_LOST
    assert state.mode == Mode.OFF and state.fault_code == 0
    assert "not answering" in state.fault_message
    assert bench.core.counters.module_lost == 1
    assert bench.core.set_mode(Mode.POSITION)[0] is False  # refused while silent
    level, _, _ = bench.core.diagnostics(bench.t)
    assert level >= 1
    bench.module_running = True
    bench.run(0.1)
    state = bench.core.state()
    assert not state.status & STATUS_MODULE_LOST and state.fault_message == ""
    assert bench.core.set_mode(Mode.POSITION)[0]  # no clear_fault needed


# ------------------------------------------------------------------ safe by construction
def _shoulder_bench(torque_loop: bool, seed: int = 2) -> Bench:
    """The README's shoulder (large module, 150 N·m) as module_sim --arm builds it."""
    from mrr_sim.module_sim_node import build_module

    bench = Bench(module_type="large", driver={"torque_loop": torque_loop})
    module = build_module("shoulder", NODE, "large", seed)
    bench.fw, bench.plant = module.firmware, module.plant
    bench.core.config.position_min, bench.core.config.position_max = -2.0943951, 2.0943951
    return bench


def _switch_effect(bench: Bench, mode: Mode, strategy: str = "", seconds: float = 0.5):
    """(largest joint motion, largest output-torque step) over ``seconds`` after a switch.

    Both from the plant's truth (the output torque without the sensor's noise), sampled every
    firmware millisecond. A step is the change of the output torque's 10 ms mean against the
    10 ms before the switch: a creeping joint that the switch stops puts a spike of a
    millisecond on the output (J ``dv``/``dt``), which is no step.
    """
    before = []
    for _ in range(10):
        bench.run(0.001)
        before.append(bench.plant.measure().output_torque)
    start_position = bench.plant.position
    start_torque = sum(before) / len(before)
    ok, message = bench.core.set_mode(mode, strategy)
    assert ok, message
    moved = torque_step = 0.0
    window: list[float] = []
    for _ in range(round(seconds * 1000)):
        bench.run(0.001)
        now = bench.plant.measure()
        moved = max(moved, abs(now.position - start_position))
        window = [*window[-9:], now.output_torque]
        if len(window) == 10:
            torque_step = max(torque_step, abs(sum(window) / 10 - start_torque))
    return moved, torque_step


@pytest.mark.parametrize("torque_loop", [True, False], ids=["torque_loop", "open_loop"])
def test_torque_entry_after_a_position_move_does_not_move_the_joint(torque_loop):
    """Regression: ~/set_mode TORQUE started from the motor torque (36 N·m held in
    the drive's friction after a move); with the module's torque loop the joint ran away."""
    bench = _shoulder_bench(torque_loop)
    try:
        bench.run(0.05)
        assert bench.core.set_mode(Mode.POSITION)[0]
        bench.core.command(bench.core.setpoint + 0.05, 0.0)
        bench.run(0.8)
        assert abs(bench.fw.motor_torque) > 5.0  # the drive holds torque in its friction
        moved, torque_step = _switch_effect(bench, Mode.TORQUE)
        assert moved < 1e-2, moved
        assert torque_step < 1.0, torque_step
        assert bench.core.mode is Mode.TORQUE and bench.fw.mode == Mode.TORQUE
    finally:
        bench.close()


@pytest.mark.parametrize("torque_loop", [True, False], ids=["torque_loop", "open_loop"])
def test_every_mode_entry_after_homing_is_bumpless(torque_loop):
    """Bumpless: POSITION -> TORQUE -> POSITION -> PASSIVE -> POSITION on the shoulder after
    homing, the module's torque loop on and off: < 1e-2 rad and < 1 N·m at each switch."""
    bench = _shoulder_bench(torque_loop)
    try:
        bench.plant.position = 0.2
        bench.run(0.05)
        ok, message = bench.request(Request.HOME)
        assert ok, message
        bench.run(3.0)
        assert bench.core.mode is Mode.POSITION and bench.core.state().status & 2
        bench.core.command(bench.core.setpoint + 0.05, 0.0)
        bench.run(0.8)
        passive = "torque_loop" if torque_loop else "model"
        effects = {}
        for mode, strategy in (
            (Mode.TORQUE, ""),
            (Mode.POSITION, ""),
            (Mode.PASSIVE, passive),
            (Mode.POSITION, ""),
        ):
            effects[len(effects), mode.name] = _switch_effect(bench, mode, strategy)
        for key, (moved, torque_step) in effects.items():
            assert moved < 1e-2, (key, effects)
            assert torque_step < 1.0, (key, effects)
        assert bench.core.mode is Mode.POSITION and bench.fw.mode == Mode.POSITION
    finally:
        bench.close()


@pytest.mark.parametrize("seed", [7, 11, 12, 13])
def test_torque_to_position_after_two_seconds_in_torque_is_bumpless(seed):
    """Bumpless, torque loop on: with 2 s in TORQUE before the switch back (the CLI's pace),
    the loop integrated the entry estimate's offset until the drive broke away; the joint
    crept at up to 0.06 rad/s and TORQUE -> POSITION stepped the output by 1.8-7.4 N·m with
    these module seeds (the firmware's stuck band, and the hold target carried to the joint)."""
    bench = _shoulder_bench(True, seed)
    try:
        bench.plant.position = 0.2
        bench.run(0.05)
        assert bench.request(Request.HOME)[0]
        bench.run(3.0)
        bench.core.command(bench.core.setpoint + 0.05, 0.0)
        bench.run(0.8)
        _switch_effect(bench, Mode.TORQUE)
        bench.run(2.0)
        assert abs(bench.plant.velocity) < 1e-3  # no creep in TORQUE
        moved, torque_step = _switch_effect(bench, Mode.POSITION)
        assert moved < 1e-2, moved
        assert torque_step < 1.0, torque_step
    finally:
        bench.close()


def test_position_entry_holds_where_the_moving_joint_is_when_the_module_enters():
    """The hold target of a POSITION entry is where the joint is when the COMMAND lands, not
    where it was at the ~/set_mode call: at 0.06 rad/s that lay 0.3 mrad behind the joint, and
    the position loop pulled it back (the last measured position is carried forward by the
    measured velocity over its age plus the one-way latency, until the module reports)."""
    bench = _shoulder_bench(True)
    try:
        bench.plant.position = 0.2
        bench.run(0.05)
        assert bench.request(Request.HOME)[0]
        bench.run(3.0)
        _switch_effect(bench, Mode.TORQUE)
        base = bench.core.setpoint
        bench.run(0.3, each_cycle=lambda: bench.core.command(base + 0.4, 0.0))
        # coasting on the loop's friction compensation (streamed: a TORQUE command expires)
        bench.run(0.4, each_cycle=lambda: bench.core.command(base, 0.0))
        velocity = bench.plant.velocity
        assert velocity > 0.03
        assert bench.core.set_mode(Mode.POSITION)[0]
        while bench.fw.mode is not Mode.POSITION:
            bench.run(0.001)
        # the target is where the module's profile brakes the joint to a stop from here
        braking = velocity * abs(velocity) / (2.0 * bench.fw.config.acceleration_limit)
        lag = abs(bench.fw.position_target - (bench.fw.position + braking))
        assert lag < 0.5 * velocity * bench.core.config.period, (lag, velocity)
        # ... so the joint stops there and is not pulled back to where it was
        path = []
        bench.run(0.4, each_cycle=lambda: path.append(bench.plant.position))
        print(
            f"stop: max {max(path) - path[0]:.6f} final {path[-1] - path[0]:.6f} v {velocity:.4f}"
        )
        assert max(path) - path[-1] < 0.1 * braking, (max(path) - path[-1], braking)
    finally:
        bench.close()


def _status(sequence, mode=Mode.OFF, fault=0, command=0, *, motor_torque=0.0, status=1):
    return codec.encode(
        Frame.STATUS,
        NODE,
        motor_current=0.0,
        motor_torque=motor_torque,
        mode=int(mode),
        fault_code=fault,
        status=status,
        command_sequence=command,
        state_sequence=sequence,
    )


def _state(position, velocity=0.0, torque=0.0):
    return codec.encode(Frame.STATE, NODE, position=position, velocity=velocity, torque=torque)


class Scripted:
    """The driver core against frames written by hand (canopen style): no firmware."""

    def __init__(self, **driver):
        self.core = DriverCore(
            DriverConfig("elbow", NODE, 40.0, -2.0, 2.0, **driver),
            module_class("mrr2").nominal_friction,
        )
        self.t = 0.0
        self.sequence = 0
        self.sent: list[tuple[int, bytes]] = []

    def rx(self, *frames):
        for arbitration_id, data in frames:
            self.core.on_frame(arbitration_id, data, self.t)

    def answer(self, position=0.3, mode=Mode.OFF, fault=0, status=1, motor_torque=0.0):
        """The module's STATE + STATUS reply to the last COMMAND."""
        self.sequence = (self.sequence + 1) & 0xFF
        command = self.core._sequence
        self.rx(
            _state(position),
            _status(self.sequence, mode, fault, command, motor_torque=motor_torque, status=status),
        )

    def cycle(self):
        frames = self.core.cycle(self.t)
        self.sent += frames
        self.t += self.core.config.period
        return frames


def _command(frames):
    decoded = [codec.decode(*f) for f in frames]
    commands = [d for d in decoded if d.frame is Frame.COMMAND]
    assert len(commands) == 1, decoded
    return commands[0].signals


def test_in_fault_the_driver_holds_then_brakes_and_never_sends_only_heartbeats():
    """Regression: in FAULT the driver sent HOST_HEARTBEATs only, which fed the
    module's watchdog while another sender's COMMANDs drove it. Byte-exact frames."""
    bus = Scripted(module_hold_time=0.1)
    bus.cycle()
    bus.answer(0.3)
    assert bus.core.connected
    assert bus.core.set_mode(Mode.POSITION)[0]
    frames = bus.cycle()
    assert frames[0] == codec.encode(
        Frame.COMMAND,
        NODE,
        mode=int(Mode.POSITION),
        sequence=bus.core._sequence,
        state_reference=bus.sequence,
        feedforward_torque=0.0,
        position_setpoint=0.3,
    )
    bus.answer(0.3, Mode.POSITION, status=0)
    # another sender's COMMAND on the module's id: a bus conflict, and the safe state
    foreign = codec.encode(
        Frame.COMMAND,
        NODE,
        mode=int(Mode.TORQUE),
        sequence=37,
        state_reference=0,
        feedforward_torque=0.0,
        torque_setpoint=30.0,
        torque_loop=0,
        rest_leak=0,
    )
    bus.rx(foreign)
    assert bus.core.mode is Mode.FAULT
    state = bus.core.state()
    assert state.fault_code == FaultCode.BUS_CONFLICT
    assert state.status & STATUS_BUS_CONFLICT
    assert "COMMAND frame on id 0x203" in state.fault_message
    level, summary, values = bus.core.diagnostics(bus.t)
    assert level == 2 and "bus conflict" in summary and values["bus_conflicts"] == "1"
    holds = []
    for _ in range(40):  # 0.16 s at 250 Hz: hold for 0.1 s, then brake
        frames = bus.cycle()
        bus.answer(0.3, Mode.POSITION, status=0)
        holds.append(frames[0])
    for frame in holds:
        assert codec.split_id(frame[0])[0] is Frame.COMMAND  # never a heartbeat
    positions = [_command([f]) for f in holds]
    phases = [(p["mode"], p.get("position_setpoint")) for p in positions]
    first_off = phases.index((int(Mode.OFF), None))
    assert set(phases[:first_off]) == {(int(Mode.POSITION), 0.3)}
    assert set(phases[first_off:]) == {(int(Mode.OFF), None)}
    assert 0.1 - 0.005 <= first_off * 0.004 <= 0.1 + 0.005
    assert all(p["feedforward_torque"] == 0.0 for p in positions)
    # the fault is reported once
    events = bus.core.take_fault_events()
    assert [code for code, _ in events] == [FaultCode.BUS_CONFLICT]
    assert bus.core.take_fault_events() == []


def test_spoofed_module_frames_with_impossible_values_are_dropped():
    """Regression: a spoofed STATUS (mode 5, fault code 13) latched FAULT, and ~/state
    republished 2132 rad, 315.5 N·m and firmware modes 6-15 unchecked."""
    bus = Scripted()
    bus.cycle()
    bus.answer(0.3)
    assert bus.core.set_mode(Mode.POSITION)[0]
    bus.cycle()
    bus.answer(0.3, Mode.POSITION, status=0, motor_torque=2.0)
    before = bus.core.state()
    bus.rx(
        _status(bus.sequence + 1, Mode.FAULT, 13, bus.core._sequence),  # undefined fault
        _status(bus.sequence + 1, 6, 0, bus.core._sequence),  # undefined mode
        _status(bus.sequence + 1, Mode.POSITION, 0, bus.core._sequence, motor_torque=315.5),
        _state(2132.0),  # far outside the module's range
        _state(0.3, velocity=30.0),  # faster than any joint
        _state(0.3, torque=300.0),  # beyond the sensor's range (2 x 40 N·m)
        _state(1.5),  # a jump of 1.2 rad within one cycle
    )
    bus.cycle()
    state = bus.core.state()
    assert state.mode == Mode.POSITION
    assert state.position == before.position == pytest.approx(0.3)
    assert state.velocity == 0.0 and state.torque == 0.0
    assert state.firmware_mode == Mode.POSITION
    assert state.torque_command == pytest.approx(2.0)
    assert bus.core.counters.implausible_frames == 7
    # a STATUS whose sequence jumps is another sender's: dropped, and a bus conflict
    bus.rx(_status(bus.sequence + 100, Mode.POSITION, 0, bus.core._sequence))
    assert bus.core.mode is Mode.FAULT
    assert bus.core.state().fault_code == FaultCode.BUS_CONFLICT


def test_a_module_restart_resynchronises_its_sequence_without_a_conflict():
    bus = Scripted()
    bus.cycle()
    bus.answer(0.3)
    for _ in range(3):
        bus.cycle()
        bus.answer(0.3)
    bus.t += 0.2  # silent for 0.2 s (restart): its numbering starts again
    bus.sequence = 200
    bus.cycle()
    bus.answer(0.3)
    assert bus.core.mode is Mode.OFF and bus.core.counters.bus_conflicts == 0


def _garbage_frame(rng: np.random.Generator) -> can.Message:
    """~Half on the module's DBC ids (every frame, host-to-module included), half elsewhere."""
    if rng.random() < 0.5:
        frame = list(codec.Frame)[int(rng.integers(0, len(codec.Frame)))]
        arbitration_id = codec.arbitration_id(frame, NODE)
        length = codec.frame_length(frame) if rng.random() < 0.8 else int(rng.integers(0, 9))
    else:
        arbitration_id = int(rng.integers(0, 0x800))
        length = int(rng.integers(0, 9))
    data = bytes(rng.integers(0, 256, size=length).tolist())
    return can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)


@pytest.mark.parametrize("torque_loop", [False, True], ids=["open_loop", "torque_loop"])
def test_garbage_on_the_module_ids_never_drives_the_joint(torque_loop):
    """Garbage once drove the module into its hard limit. 5 s of ~1 kHz random frames, half
    on the module's ids (host-to-module included). The module moves < 0.05 rad and ends held;
    ~/state stays plausible."""
    bench = _shoulder_bench(torque_loop)
    rng = np.random.default_rng(19)
    try:
        bench.run(0.05)
        assert bench.core.set_mode(Mode.POSITION)[0]
        bench.run(0.3)
        start = bench.plant.position
        states = len(bench.states)
        farthest = 0.0
        for _ in range(5000):  # 5 s, one frame per firmware millisecond
            bench.module_bus.send(_garbage_frame(rng))
            bench.run(0.001)
            farthest = max(farthest, abs(bench.plant.position - start))
        bench.run(0.5)
        assert farthest < 0.05, farthest
        cfg = bench.core.config
        for s in bench.states[states:]:
            assert cfg.position_min - 0.25 <= s.position <= cfg.position_max + 0.25
            assert abs(s.torque_command) <= cfg.rated_torque
            assert abs(s.torque) <= 2.0 * cfg.rated_torque
            assert s.firmware_mode in {m.value for m in Mode}
            assert s.fault_code in {f.value for f in FaultCode}
        state = bench.core.state()
        assert state.mode == Mode.FAULT and state.fault_code == FaultCode.BUS_CONFLICT
        # held: in POSITION at the position held, or braked
        held = bench.fw.mode == Mode.POSITION or bench.fw.flags & 1
        assert held, (bench.fw.mode, bench.fw.flags)
        assert bench.core.counters.bus_conflicts > 0
    finally:
        bench.close()


def test_a_refused_set_mode_changes_nothing(bench):
    """Regression: SetMode {PASSIVE, strategy trend, motion_trend 5} was refused,
    yet the strategy became trend."""
    bench.run(0.05)
    assert bench.core.set_mode(Mode.POSITION)[0]
    before = (bench.core.mode, bench.core.setpoint, bench.core.passive.strategy)
    ok, message = bench.core.set_mode(Mode.PASSIVE, strategy="trend", trend=5)
    assert not ok and "trend" in message
    assert (bench.core.mode, bench.core.setpoint, bench.core.passive.strategy) == before
    assert bench.core.passive.trend == 0
    ok, message = bench.core.set_mode(Mode.PASSIVE, strategy="magic", trend=1)
    assert not ok and bench.core.passive.trend == 0
    assert bench.core.set_mode(Mode.PASSIVE)[0]
    assert bench.core.state().passive_strategy == "model"


def test_late_answers_are_no_module_loss_but_silence_is_found_in_3_cycles_plus_20_ms():
    """Regression: with 6 ms (1.5 cycles) module_sim's 8-10 ms late answers faulted
    the README's example. The defaults now allow them and still find a silent module fast."""
    bench = Bench(module_type="large")
    late = []  # the module's replies, held back
    original = bench._module_tx

    def delayed_tx():
        # every 50th firmware ms the module answers 10 ms late (its process was preempted)
        for frame in bench.fw.drain():
            due = bench.t + (0.010 if bench.tick % 50 < 10 else 0.0)
            late.append((max(due, late[-1][0]) if late else due, frame))  # in order
        due = [f for at, f in late if at <= bench.t + 1e-9]
        late[:] = [(at, f) for at, f in late if at > bench.t + 1e-9]
        for arbitration_id, data in due:
            bench.module_bus.send(
                can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
            )

    try:
        bench._module_tx = delayed_tx
        bench.run(0.05)
        ok, message = bench.core.set_mode(Mode.POSITION)
        assert ok, (message, bench.core.counters)
        bench.run(2.0)
        assert bench.core.mode is Mode.POSITION, bench.core.fault_message
        assert bench.core.counters.module_lost == 0
        bench._module_tx = original
        bench.module_running = False
        silent_at = bench.t
        while not bench.core.state().status & STATUS_MODULE_LOST:
            bench.run(0.001)
        assert bench.t - silent_at <= 3 * 0.004 + 0.035 + 0.001
    finally:
        bench.close()


def test_a_lost_module_that_comes_back_is_commanded_to_hold_first():
    """Regression: after MODULE_LOST the module kept its 15 N·m of TORQUE."""
    bus = Scripted()
    bus.cycle()
    bus.answer(0.3)
    assert bus.core.set_mode(Mode.TORQUE)[0]
    assert bus.core.command(15.0, 0.0)[0]
    bus.cycle()
    bus.answer(0.3, Mode.TORQUE, status=0, motor_torque=15.0)
    for _ in range(12):  # silent module
        frames = bus.cycle()
    assert bus.core.state().fault_code == FaultCode.MODULE_LOST
    signals = _command(frames)
    assert signals["mode"] == Mode.POSITION and signals["position_setpoint"] == 0.3
    # it comes back 2 mrad further: it is held where it is now
    bus.answer(0.302, Mode.TORQUE, status=0, motor_torque=15.0)
    signals = _command(bus.cycle())
    assert signals["mode"] == Mode.POSITION
    assert signals["position_setpoint"] == pytest.approx(0.302)
    assert signals["feedforward_torque"] == 0.0


def test_own_echoes_are_no_conflict_and_old_ones_are_forgotten():
    """udp_multicast loops every frame back to its sender: those are no second sender. A
    COMMAND's bytes repeat every 64 sequence numbers (a soak found the first echo
    bookkeeping taking them for another sender's after 768 cycles)."""
    for echo_every in (1, 3):  # every echo back; or only some (SocketCAN sends none back)
        bus = Scripted()
        bus.cycle()
        bus.answer(0.3)
        assert bus.core.set_mode(Mode.POSITION)[0]
        for k in range(1300):  # five wraps of the sequence, more than SENT_MEMORY frames
            frames = bus.cycle()
            if k % echo_every == 0:
                bus.rx(*frames)
            bus.answer(0.3, Mode.POSITION, status=0)
        assert bus.core.mode is Mode.POSITION, bus.core.fault_message
        assert bus.core.counters.bus_conflicts == 0
        assert bus.core.counters.own_echoes >= 1300 // echo_every
    # the bookkeeping alone: 1300 COMMANDs, each echoed before the next is sent
    core = Scripted().core
    for k in range(1300):
        frame = (
            codec.arbitration_id(Frame.COMMAND, NODE),
            bytes([(k % 4) << 6, (k >> 2) % 16, 0, 0, 0, 0, 0, 0]),
        )
        core._record_sent(frame)
        core.on_frame(*frame, 0.0)
    assert core.counters.own_echoes == 1300 and core.counters.foreign_commands == 0


def test_a_home_request_on_its_way_is_not_aborted_by_the_next_off_command():
    """In OFF the driver sends COMMAND OFF every cycle; one that reached the module after its
    HOME request, before the answer, aborted the homing (seen through ./mrr home)."""
    bus = Scripted()
    bus.cycle()
    bus.answer(0.3)
    token, _frames, _ = bus.core.start_request(Request.HOME, bus.t)
    assert token is not None
    sent = bus.cycle()  # the answer is not in yet
    assert codec.split_id(sent[0][0])[0] is Frame.HOST_HEARTBEAT  # (a config write may follow)


def test_each_command_names_the_newest_state_decoded():
    """COMMAND.state_reference is the number of the newest STATE the core has decoded when
    it builds the COMMAND: the STATUS's number, plus the STATEs decoded after it."""
    bus = Scripted()
    assert _command(bus.cycle())["state_reference"] == 0  # no STATE yet
    bus.answer(0.3)
    assert bus.sequence == 1
    assert _command(bus.cycle())["state_reference"] == 1
    for _ in range(5):
        bus.answer(0.3)
        assert _command(bus.cycle())["state_reference"] == bus.sequence
    # STATEs without their STATUS (the lean cycle): counted on from the last STATUS
    bus.rx(_state(0.3))
    assert _command(bus.cycle())["state_reference"] == bus.sequence + 1
    bus.rx(_state(0.3), _state(0.3))
    assert _command(bus.cycle())["state_reference"] == bus.sequence + 3
    # a STATE that is dropped as impossible is not counted
    bus.rx(_state(2132.0))
    assert _command(bus.cycle())["state_reference"] == bus.sequence + 3
    # the next STATUS gives the module's own number again
    bus.sequence += 4
    bus.rx(_state(0.3), _status(bus.sequence, command=bus.core._sequence))
    assert _command(bus.cycle())["state_reference"] == bus.sequence
    assert bus.core.counters.dropped_frames == 0 and bus.core.counters.bus_conflicts == 0
    # wraps with the module's 8-bit numbering
    bus.sequence = 255
    bus.core.module.state_number = 255
    bus.rx(_state(0.3))
    assert _command(bus.cycle())["state_reference"] == 0


def test_the_firmware_measures_one_period_of_age_against_the_driver():
    """Over the virtual bus the firmware's age of each COMMAND is the period plus the 1 ms
    between its sampling tick and its STATE: the driver named the newest STATE every time."""
    bench = Bench()
    try:
        references = []

        def each_cycle():
            references.append(bench.fw._state_sequence)

        bench.run(0.1)
        assert bench.core.set_mode(Mode.POSITION)[0]
        bench.spy()
        bench.run(1.0, each_cycle)
        sent = [
            codec.decode(m.arbitration_id, bytes(m.data)).signals["state_reference"]
            for m in bench.spy()
            if codec.split_id(m.arbitration_id)[0] is Frame.COMMAND
        ]
        assert sent == references  # the module's newest STATE, as the driver decoded it
        figures = bench.fw.latency_figures()
        for key in ("p50", "p99", "max"):
            assert figures[f"sensor_to_actuation_{key}_ms"] == pytest.approx(5.0, abs=1e-6)
    finally:
        bench.close()


@pytest.mark.parametrize("interval", [2, 4])
def test_lean_cycle_holds_position_without_loss_or_sequence_alarms(interval):
    """STATUS after every ``interval``-th STATE only (written to the module on connect): the
    driver holds POSITION for 4 s with no MODULE_LOST, no dropped frames, no resync and no
    bus conflict, sees ~1/interval STATUS frames, and a module fault reaches it within one
    cycle."""
    bench = Bench(driver={"status_interval": interval})
    try:
        bench.run(0.2)
        assert bench.fw.config.status_interval == interval
        assert bench.core.config_status == "ok"
        assert bench.core.set_mode(Mode.POSITION)[0]
        bench.core.command(0.4, 0.0)
        bench.spy()
        bench.run(4.0)
        kinds = [codec.split_id(m.arbitration_id)[0] for m in bench.spy()]
        states, statuses = kinds.count(Frame.STATE), kinds.count(Frame.STATUS)
        assert states == pytest.approx(1000, abs=2)
        assert statuses == pytest.approx(states / interval, abs=2)
        c = bench.core.counters
        assert not any(s.status & STATUS_MODULE_LOST for s in bench.states)
        assert c.module_lost == 0 and c.dropped_frames == 0 and c.sequence_resyncs == 0
        assert c.bus_conflicts == 0 and c.implausible_frames == 0
        assert bench.core.mode is Mode.POSITION
        assert bench.plant.position == pytest.approx(0.4, abs=5e-3)
        assert bench.fw.latency_figures()["sensor_to_actuation_p99_ms"] == pytest.approx(5.0)
        # the command-to-state latency is still measured, on the STATUS frames that come
        p50, p99 = bench.core.latency_percentiles()
        assert 0.0 <= p50 <= p99 < 0.004
        # a fault between two cycles reaches the host at the next one
        bench.run(0.002)
        bench.fw.inject_fault()
        bench.run(0.001)  # the firmware's tick sends EMCY + STATUS at once
        cycles = len(bench.states)
        while len(bench.states) == cycles:
            bench.run(0.001)
        assert bench.states[-1].mode == Mode.FAULT
        assert bench.states[-1].fault_code == FaultCode.INJECTED
    finally:
        bench.close()


def test_lean_cycle_still_finds_a_jump_and_a_repeat():
    """With STATUS every 4th STATE a STATUS must have advanced by the STATEs received; one
    that jumps, or repeats with nothing changed, is another sender's."""
    bus = Scripted(status_interval=4)
    bus.cycle()
    bus.answer(0.3)
    for _ in range(3):
        bus.rx(_state(0.3))
        bus.cycle()
    bus.sequence += 4
    bus.rx(_state(0.3), _status(bus.sequence, command=bus.core._sequence))
    assert bus.core.counters.bus_conflicts == 0 and bus.core.counters.dropped_frames == 0
    bus.rx(_status(bus.sequence, command=bus.core._sequence))  # a repeat, nothing changed
    assert bus.core.counters.bus_conflicts == 1
    bus.rx(*[_status(bus.sequence, command=bus.core._sequence)] * 3)  # repeats never resync
    assert bus.core.counters.sequence_resyncs == 0
    other = Scripted(status_interval=4)
    other.cycle()
    other.answer(0.3)
    other.rx(_state(0.3), _status(other.sequence + 40, command=other.core._sequence))
    assert other.core.counters.bus_conflicts == 1
    # a STATUS on a change (brake released) repeats the number legitimately
    third = Scripted(status_interval=4)
    third.cycle()
    third.answer(0.3)
    third.rx(_status(third.sequence, status=0, command=third.core._sequence))
    assert third.core.counters.bus_conflicts == 0


def test_status_interval_is_validated():
    for bad in (0, 33, 2.5):
        with pytest.raises(ConfigError):
            DriverConfig("elbow", NODE, 40.0, -2.0, 2.0, status_interval=bad)
    with pytest.raises(ConfigError):
        DriverConfig("elbow", NODE, 40.0, -200.0, 2.0)  # beyond the COMMAND's range


def test_a_torque_command_that_stops_coming_expires_into_a_bumpless_hold_then_the_brake():
    """Issue 22: a commander that falls silent in TORQUE (dead or hung) leaves the joint held,
    then braked; the stale torque is never re-sent for long. The hold carries the torque the
    joint carried as its feed-forward, so the joint does not sag into the hold."""
    bench = Bench(driver={"torque_loop": True, "module_hold_time": 0.3})
    try:
        bench.run(0.05)
        assert bench.core.set_mode(Mode.TORQUE)[0]
        entry = bench.core.setpoint
        bench.run(0.5, each_cycle=lambda: bench.core.command(entry, 0.0))
        assert bench.core.state().mode == Mode.TORQUE  # a streamed command stays valid
        start = bench.plant.position
        carried = bench.core.module.mean_torque
        bench.states.clear()
        bench.run(1.0)  # the commander is gone
        timeout = bench.core.config.effective_command_timeout
        faulted = next(s for s in bench.states if s.mode == Mode.FAULT)
        assert faulted.fault_code == FaultCode.COMMAND_EXPIRED
        assert "command expired" in faulted.fault_message
        index = bench.states.index(faulted)
        assert index * bench.core.config.period <= timeout + 2 * bench.core.config.period
        assert bench.core.hold_feedforward == pytest.approx(carried, abs=0.5)
        held = bench.states[index : index + 50]  # 0.2 s of the 0.3 s hold
        assert any(s.firmware_mode == Mode.POSITION for s in held)
        assert abs(bench.plant.position - start) < 5e-3
        last = bench.states[-1]
        assert last.firmware_mode == Mode.OFF and last.status & 1  # braked after the hold
        assert bench.core.counters.expired_commands == 1
    finally:
        bench.close()


def test_the_entry_torque_and_a_position_setpoint_do_not_expire():
    """Only a commander's TORQUE stream expires: a TORQUE entry no one has commanded yet holds
    its own (sensed) torque, and a POSITION setpoint is a hold by itself."""
    bench = Bench(driver={"torque_loop": True})
    try:
        bench.run(0.05)
        assert bench.core.set_mode(Mode.TORQUE)[0]
        bench.run(0.5)
        assert bench.core.state().mode == Mode.TORQUE
        assert bench.core.set_mode(Mode.POSITION)[0]
        bench.core.command(bench.core.module.position, 0.0)
        bench.run(0.5)
        assert bench.core.state().mode == Mode.POSITION
        assert bench.core.counters.expired_commands == 0
    finally:
        bench.close()


def test_command_timeout_is_validated():
    with pytest.raises(ConfigError, match="command_timeout"):
        DriverConfig(
            module="m", node_id=1, rated_torque=10.0, position_min=-1, position_max=1,
            command_timeout=-0.1,
        )  # fmt: skip


def test_a_torque_stamped_before_a_switch_to_position_is_dropped_and_the_hold_stays():
    """A torque streamed up to a switch to POSITION and taken after it would be read as a
    position (N·m as rad). Stamped before the switch, it is dropped and counted; the setpoint
    stays the measured hold. A command stamped after the switch is taken."""
    bench = Bench(driver={"torque_loop": True})
    try:
        clock = 1000.0  # the node clock (sim time, say): not the core's monotonic `now`
        bench.plant.position = 0.3
        bench.run(0.05)
        assert bench.core.set_mode(Mode.TORQUE, stamp=clock)[0]
        torque = bench.core.setpoint  # the entry's: the joint stays where it is
        stamped = clock + 0.1
        bench.run(0.1, each_cycle=lambda: bench.core.command(torque, 0.0, stamp=stamped))
        assert bench.core.state().mode == Mode.TORQUE
        switch = clock + 0.2
        assert bench.core.set_mode(Mode.POSITION, stamp=switch)[0]
        hold = bench.core.setpoint
        assert hold == pytest.approx(bench.plant.position, abs=2e-3)
        assert abs(torque - hold) > 0.1  # read as a position, the torque would move the joint
        for late in (stamped, switch):  # in flight during the switch; stamped with it
            accepted, reason = bench.core.command(torque, 0.0, stamp=late)
            assert not accepted
            assert "not after the switch to POSITION" in reason and "dropped" in reason
        assert bench.core.setpoint == hold
        assert bench.core.counters.commands_stale_after_switch == 2
        assert bench.core.counters.refused_commands == 0
        bench.run(0.3)
        assert bench.core.state().setpoint == pytest.approx(bench.plant.position, abs=5e-3)
        assert abs(bench.plant.position - hold) < 5e-3
        _, _, values = bench.core.diagnostics(bench.t)
        assert values["commands_stale_after_switch"] == "2"
        target = hold + 0.2
        assert bench.core.command(target, 0.0, stamp=switch + 0.004) == (True, "")
        assert bench.core.setpoint == pytest.approx(target)
        bench.run(1.0)
        assert bench.core.state().position == pytest.approx(target, abs=5e-3)
        assert bench.core.counters.commands_stale_after_switch == 2
    finally:
        bench.close()


def test_a_position_stamped_before_a_switch_to_torque_is_not_taken_as_a_torque():
    bench = Bench(driver={"torque_loop": True})
    try:
        bench.run(0.05)
        assert bench.core.set_mode(Mode.POSITION, stamp=5.0)[0]
        assert bench.core.command(0.4, 0.0, stamp=5.01)[0]
        assert bench.core.set_mode(Mode.TORQUE, stamp=5.02)[0]
        entry = bench.core.setpoint
        assert not bench.core.command(0.4, 0.0, stamp=5.01)[0]
        assert bench.core.setpoint == entry  # the bumpless entry torque, not 0.4 N·m
        bench.run(0.3)  # no command taken in this entry: its own torque does not expire
        assert bench.core.state().mode == Mode.TORQUE
        assert bench.core.counters.commands_stale_after_switch == 1
    finally:
        bench.close()


def test_unstamped_commands_are_taken_as_before_and_counted():
    """A zero stamp (a simple script's command) cannot be ordered against a switch: accepted
    as before, counted in commands_unstamped (the node reports it once). A command with no
    message (stamp None: a node of the same process, on the loop) is neither checked nor
    counted."""
    bench = Bench()
    try:
        bench.run(0.05)
        assert bench.core.set_mode(Mode.POSITION, stamp=50.0)[0]
        assert bench.core.command(0.3, 0.0, stamp=0.0) == (True, "")
        assert bench.core.setpoint == pytest.approx(0.3)
        assert bench.core.command(0.35, 0.0) == (True, "")
        assert bench.core.setpoint == pytest.approx(0.35)
        counters = bench.core.counters
        assert counters.commands_unstamped == 1
        assert counters.commands_stale_after_switch == 0
        # a switch with no time (a caller without a clock): nothing is checked after it
        assert bench.core.set_mode(Mode.POSITION)[0]
        assert bench.core.command(0.2, 0.0, stamp=1.0)[0]
    finally:
        bench.close()


def test_the_shutdown_frames_put_a_torque_module_into_a_hold_where_it_is():
    """Shutdown is a safe state: the host's last frames (two, since the module enters a new
    mode on the second of two in a row) switch a module in TORQUE to POSITION at its measured
    position; after the host falls silent the module's watchdog holds it, then brakes."""
    bench = Bench(driver={"module_hold_time": 0.2})
    try:
        bench.run(0.05)
        assert bench.core.set_mode(Mode.TORQUE)[0]
        bench.run(0.3, each_cycle=lambda: bench.core.command(0.0, 0.0))
        assert bench.fw.mode is Mode.TORQUE
        frames = bench.core.shutdown_frames(bench.t)
        commands = [codec.decode(*frame).signals for frame in frames]
        assert [c["mode"] for c in commands] == [Mode.POSITION, Mode.POSITION]
        assert commands[1]["sequence"] == (commands[0]["sequence"] + 1) % 64
        assert commands[0]["position_setpoint"] == pytest.approx(bench.core.module.position)
        bench.host_send(frames)
        assert bench.fw.mode is Mode.POSITION
        start = bench.plant.position
        bench.host_send([])  # nothing more from the host
        for _ in range(400):  # 0.4 s of module time, the host silent
            actuation = bench.fw.control(bench.t, bench.plant.measure())
            bench.plant.apply(actuation.motor_torque, actuation.brake_engaged)
            bench.plant.step(0.001)
            bench.t += 0.001
        assert abs(bench.plant.position - start) < 5e-3
        assert bench.fw.mode is Mode.FAULT and bench.fw.flags & Flag.BRAKE_ENGAGED
    finally:
        bench.close()


def test_a_fault_during_a_hold_keeps_the_hold_target():
    """A task that stopped holds every joint; a fault that comes then (the campaign's bus
    conflict, 20-40 ms later) keeps the target each module is braking toward instead of
    latching a new one further on, which strained the grasped door's closed chain."""
    bench = Bench()
    try:
        bench.run(0.05)
        assert bench.core.set_mode(Mode.TORQUE)[0]
        bench.run(0.15, each_cycle=lambda: bench.core.command(16.0, 0.0))
        assert abs(bench.plant.velocity) > 0.05
        assert bench.core.set_mode(Mode.POSITION)[0]
        while bench.core.module.firmware_mode != Mode.POSITION:
            bench.run(0.001)
        bench.run(0.008)
        target = bench.fw.position_target
        assert abs(bench.plant.velocity) > 0.01  # still braking
        # another sender's REQUEST on this module's id: a bus conflict, FAULT
        bench.spy_bus.send(
            can.Message(
                arbitration_id=codec.arbitration_id(Frame.REQUEST, NODE),
                data=bytes([2, 200, 0]),
                is_extended_id=False,
            )
        )
        bench.run(0.02)
        assert bench.core.mode is Mode.FAULT
        assert bench.core.hold_position == pytest.approx(target, abs=2e-6)  # 1 µrad on the wire
        assert bench.fw.position_target == pytest.approx(target, abs=2e-6)
    finally:
        bench.close()
