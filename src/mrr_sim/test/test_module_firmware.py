"""Firmware model: each mode, watchdog, limits, homing, sensors, fault injection."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from mrr_protocol.codec import FaultCode, Frame, Parameter, Request, Result
from mrr_protocol.exceptions import ProtocolError
from mrr_sim.joint_friction import JointFriction, module_friction
from mrr_sim.joint_plant import JointMeasurement, JointPlant
from mrr_sim.module_firmware import (
    COMMAND_TRANSITIONS,
    Flag,
    Mode,
    ModuleFirmware,
    firmware_config,
)

from mrr_protocol import codec

NODE = 3
DT = 0.001


class Rig:
    """Firmware + standalone plant + a scripted host, stepped at 1 kHz."""

    def __init__(self, module_type="mrr2", friction=None, position=0.0, **overrides):
        self.fw = ModuleFirmware(
            firmware_config(module_type, NODE, **overrides), np.random.default_rng(7)
        )
        self.plant = JointPlant(0.05, 0.3, friction, position=position)
        self.t = 0.0
        self.frames: list[tuple[float, codec.Decoded]] = []
        self.bad_frames = 0
        self.seq = 0
        self.token = 0

    def send(self, frame, **signals):
        arbitration_id, data = codec.encode(frame, NODE, **signals)
        self.fw.receive(arbitration_id, data, self.t)
        self._collect()

    def command(self, mode, setpoint=0.0, feedforward=0.0, torque_loop=0, state_reference=None):
        self.seq = (self.seq + 1) % codec.COMMAND_SEQUENCE_MODULO
        if state_reference is None:  # the newest STATE sent, as a host that keeps up names
            state_reference = self.fw._state_sequence
        signals = {
            "mode": int(mode),
            "sequence": self.seq,
            "state_reference": state_reference,
            "feedforward_torque": feedforward,
        }
        if mode == Mode.POSITION:
            signals["position_setpoint"] = setpoint
        elif mode == Mode.TORQUE:
            signals["torque_setpoint"] = setpoint
            signals["torque_loop"] = torque_loop
            signals["rest_leak"] = 0
        self.send(Frame.COMMAND, **signals)

    def enter(self, mode, setpoint=0.0):
        """COMMANDs naming ``mode`` until the module is in it: it enters a new mode on the second
        taken (a host that has no STATE to name yet has its first refused)."""
        for _ in range(3):
            self.command(mode, setpoint)
            if self.fw.mode is mode:
                return
        raise AssertionError(f"the module did not enter {mode.name}")

    def request(self, request, argument=0):
        self.token = (self.token + 1) & 0xFF
        self.send(Frame.REQUEST, request=int(request), token=self.token, argument=argument)
        return self.last(Frame.RESPONSE)

    def _collect(self):
        for arbitration_id, data in self.fw.drain():
            try:
                self.frames.append((self.t, codec.decode(arbitration_id, data)))
            except ProtocolError:
                self.bad_frames += 1

    def step(self, duration, host=None):
        """Run for ``duration`` s; ``host()`` is called every ms (e.g. to send commands)."""
        for _ in range(round(duration / DT)):
            if host is not None:
                host()
            actuation = self.fw.control(self.t, self.plant.measure())
            self.plant.apply(actuation.motor_torque, actuation.brake_engaged)
            self.plant.step(DT)
            self.t += DT
            self._collect()

    def last(self, frame):
        for _, decoded in reversed(self.frames):
            if decoded.frame is frame:
                return decoded.signals
        raise AssertionError(f"no {frame} received")

    def of(self, frame):
        return [(t, d.signals) for t, d in self.frames if d.frame is frame]


def test_off_mode_brakes_and_applies_no_torque():
    rig = Rig()
    rig.plant.external_torque = 20.0
    rig.step(0.2, host=lambda: rig.send(Frame.HOST_HEARTBEAT, counter=1))
    status = rig.last(Frame.STATUS)
    assert status["mode"] == Mode.OFF
    assert status["status"] & Flag.BRAKE_ENGAGED
    assert status["motor_torque"] == 0.0
    assert rig.plant.position == 0.0


def test_position_mode_reaches_target_within_rate_limits():
    rig = Rig(friction=JointFriction(module_friction("mrr2")))
    cfg = rig.fw.config
    velocities, references = [], []

    def host():
        rig.command(Mode.POSITION, 0.6)
        velocities.append(rig.plant.velocity)
        references.append(rig.fw._ref_velocity)

    rig.step(2.0, host)
    assert rig.last(Frame.STATE)["position"] == pytest.approx(0.6, abs=2e-3)
    assert not rig.last(Frame.STATUS)["status"] & Flag.BRAKE_ENGAGED
    assert max(abs(v) for v in velocities) <= cfg.velocity_limit * 1.15
    # the reference the loop tracks obeys the acceleration limit exactly
    # (the last step may snap a residual of at most 2 a dt to zero at the target)
    assert np.max(np.abs(np.diff(references[1:]))) <= 2 * cfg.acceleration_limit * DT + 1e-9
    assert np.percentile(np.abs(np.diff(references[1:])), 99) <= cfg.acceleration_limit * DT + 1e-9
    assert max(abs(v) for v in references) <= cfg.velocity_limit


def test_position_entry_ramps_from_measured_position_not_to_stale_setpoint():
    rig = Rig(position=0.3)
    rig.step(0.01, host=lambda: rig.send(Frame.HOST_HEARTBEAT, counter=0))
    positions = []

    def host():
        rig.command(Mode.POSITION, -0.5)  # far away: must ramp, not jump
        positions.append(rig.plant.position)

    rig.step(0.05, host)
    # in 50 ms with a_max = 6 rad/s^2 the joint can move at most a t^2 / 2 = 7.5 mrad
    assert abs(positions[-1] - 0.3) < 0.5 * rig.fw.config.acceleration_limit * 0.05**2 * 1.5


def test_torque_mode_tracks_setpoint_and_clamps_at_rating():
    rig = Rig()
    rig.plant.hard_stop_max = 0.0  # joint pressed against a stop: motor torque is measurable
    rig.step(0.05, host=lambda: rig.command(Mode.TORQUE, 10.0, feedforward=2.0))
    status = rig.last(Frame.STATUS)
    assert status["mode"] == Mode.TORQUE
    assert status["motor_torque"] == pytest.approx(12.0, abs=0.01)
    assert status["motor_current"] == pytest.approx(12.0 / rig.fw.config.torque_per_amp, abs=0.05)
    assert not status["status"] & Flag.SETPOINT_CLAMPED
    rig.step(0.05, host=lambda: rig.command(Mode.TORQUE, 1000.0))
    status = rig.last(Frame.STATUS)
    assert status["motor_torque"] == pytest.approx(rig.fw.config.rated_torque, abs=0.01)
    assert status["status"] & Flag.SETPOINT_CLAMPED


def test_torque_sensor_reads_minus_external_torque_when_stuck():
    rig = Rig(friction=JointFriction(module_friction("mrr2")))
    rig.plant.external_torque = 8.0  # below the 15 N*m breakaway: the joint stays stuck
    rig.step(0.3, host=lambda: rig.command(Mode.TORQUE, 0.0))
    torques = [s["torque"] for _, s in rig.of(Frame.STATE)[-200:]]
    assert np.mean(torques) == pytest.approx(-8.0, abs=0.02)
    assert np.std(torques) == pytest.approx(rig.fw.config.torque_noise, rel=0.25)


def test_torque_loop_makes_the_output_torque_follow_the_command_through_friction():
    """COMMAND.torque_loop = 1: the output torque sensor, not the motor current, meets the
    command while the joint moves; open loop the drive friction comes off it."""
    friction = JointFriction(module_friction("mrr2"))
    results = {}
    for loop in (0, 1):
        rig = Rig(friction=friction)
        # The load on the output: -20 N·m of a (viscous) environment per rad/s, so the joint
        # settles at a speed where the output torque balances it (inside its range).
        plant = rig.plant
        plant.external_torque = lambda position, time, plant=plant: -20.0 * plant.velocity
        rig.step(0.8, host=lambda r=rig, on=loop: r.command(Mode.TORQUE, 25.0, 0.0, on))
        torques = [s["torque"] for _, s in rig.of(Frame.STATE)[-200:]]
        results[loop] = (float(np.mean(torques)), rig.plant.velocity, rig.fw.motor_torque)
    open_torque, open_speed, open_motor = results[0]
    closed_torque, closed_speed, closed_motor = results[1]
    assert open_motor == pytest.approx(25.0, abs=0.05)  # open loop: the current, not the output
    assert open_torque < 25.0 - 5.0  # the kinetic friction (> 5 N·m) came off it
    # the loop meets it at the output (within the lag of its integral behind the position-
    # dependent friction ripple at 1.2 rad/s, about 0.5 N·m here)
    assert closed_torque == pytest.approx(25.0, abs=1.0)
    assert closed_motor > 25.0 + 5.0  # by driving the friction on top
    assert closed_speed == pytest.approx(25.0 / 20.0, rel=0.05)  # and the load sees all of it
    assert open_speed < closed_speed


def test_torque_loop_leaves_the_rotor_inertia_to_the_joint():
    """The loop observes the friction, tau_f = tau_m - tau_s - J_r qdd; it does not cancel the
    rotor's inertia (which made it ring against the DAUJ's compliant transmission)."""
    rig = Rig(friction=None)  # frictionless drive, no load: 0.05 rotor + 0.3 link, kg*m^2
    rig.step(0.002, host=lambda: rig.command(Mode.TORQUE, 0.0, 0.0, 1))
    v0 = rig.plant.velocity
    rig.step(0.2, host=lambda: rig.command(Mode.TORQUE, 3.5, 0.0, 1))
    acceleration = (rig.plant.velocity - v0) / 0.2
    # the whole inertia: 3.5 / 0.35 = 10 rad/s^2 (a loop cancelling J_r would reach 11.7)
    assert acceleration == pytest.approx(3.5 / 0.35, rel=0.03)
    assert abs(rig.fw.motor_torque - 3.5) < 0.2  # with no friction to take up, x stays ~0


def _reversal_time(**overrides):
    """Seconds a torque-looped MRR2 drive takes to reverse under a small torque command.

    A viscous environment (20 N·m·s/rad) on the output; +0.5 N·m drives the joint positive,
    then -0.5 N·m. The drive sticks at the turn and its loop must carry x across the friction
    band (+13.6 kinetic to -19.6 static N·m) on an error of only the command's 0.5 N·m.
    """
    rig = Rig(friction=JointFriction(module_friction("mrr2")), **overrides)
    plant = rig.plant
    plant.external_torque = lambda position, time: -20.0 * plant.velocity
    rig.step(0.5, host=lambda: rig.command(Mode.TORQUE, 0.5, 0.0, 1))
    assert plant.velocity > 0.01  # moving positive at about 0.5 / 20 rad/s
    start = rig.t
    while plant.velocity >= 0.0 and rig.t - start < 1.0:
        rig.step(DT, host=lambda: rig.command(Mode.TORQUE, -0.5, 0.0, 1))
    return rig.t - start


def test_torque_loop_integrates_faster_while_the_drive_is_stuck():
    """While the drive is stuck the torque sensor reads the load, not the motor, so the loop is
    open and its gain cannot destabilise it: the module integrates at torque_loop_rest_gain
    there, and a reversal crosses the friction band in a fraction of the time."""
    config = firmware_config("mrr2", NODE)
    assert config.torque_loop_rest_gain > config.torque_loop_gain
    fast = _reversal_time()
    slow = _reversal_time(torque_loop_rest_gain=config.torque_loop_gain)
    # 33 N·m at 0.5 N·m of error: 0.11 s at 600 1/s, 0.02 s (+ the 5 ms dwell) at 3000 1/s
    assert slow > 0.09
    assert fast < 0.5 * slow


def test_entering_torque_with_the_loop_keeps_the_output_torque_of_a_stuck_drive():
    """After a position move the drive sticks with the position loop's torque pressed into its
    friction (the output carries none of it). Entering TORQUE with the loop must not hand that
    torque to the output: the loop's reference starts at the output torque the sensor reads."""
    rig = Rig(friction=JointFriction(module_friction("mrr2")))
    rig.step(0.05, host=lambda: rig.command(Mode.POSITION, 0.0))
    rig.step(1.0, host=lambda: rig.command(Mode.POSITION, 0.3))
    rig.step(0.5, host=lambda: rig.command(Mode.POSITION, 0.3))  # there, at rest
    # the position loop holds about the drive's breakaway torque (15 N·m), the output none
    assert rig.fw.motor_torque > 10.0
    assert abs(rig.plant.measure().output_torque) < 0.1
    before = rig.plant.position
    torques = []

    def host():
        rig.command(Mode.TORQUE, 0.0, 0.0, 1)
        torques.append(rig.plant.measure().output_torque)

    rig.step(0.3, host=host)
    assert abs(rig.plant.position - before) < 2e-3  # the joint did not break away (6 mrad)
    assert max(abs(t) for t in torques) < 1.0  # nor did the output carry the held 15 N·m (4.5)


@pytest.mark.parametrize("offset", [-0.06, 0.06])
def test_torque_loop_does_not_creep_a_stuck_drive_on_an_offset_below_the_sensor_noise(offset):
    """A host's estimate of the load misses it by a few hundredths of a N·m (8 noisy samples).
    The stuck drive hides x from the sensor; integrating that offset pushed x through the
    large module's 36 N·m breakaway within 2 s and the joint crept off at up to 0.06 rad/s,
    which TORQUE -> POSITION then had to stop (a 1.6-2.6 N·m step of the output torque)."""
    rig = Rig("large", friction=JointFriction(module_friction("large")))
    rig.step(0.05, host=lambda: rig.command(Mode.POSITION, 0.0))
    rig.step(0.5, host=lambda: rig.command(Mode.POSITION, 0.05))
    rig.step(0.5, host=lambda: rig.command(Mode.POSITION, 0.05))  # there, at rest
    before = rig.plant.position
    rig.step(3.0, host=lambda: rig.command(Mode.TORQUE, offset, 0.0, 1))
    assert rig.fw.torque_loop and rig.fw.mode is Mode.TORQUE
    assert abs(rig.plant.position - before) < 1e-4, rig.plant.position - before
    assert abs(rig.fw._torque_integral) < 5.0  # x stays far from the breakaway


def test_torque_loop_breaks_a_stuck_drive_away_on_a_push_beyond_the_noise():
    """The other side of the band: a command 0.5 N·m above the load still starts the joint."""
    rig = Rig("large", friction=JointFriction(module_friction("large")))
    rig.step(0.05, host=lambda: rig.command(Mode.POSITION, 0.0))
    rig.step(0.5, host=lambda: rig.command(Mode.POSITION, 0.0))
    before = rig.plant.position
    rig.step(1.0, host=lambda: rig.command(Mode.TORQUE, 0.5, 0.0, 1))
    assert rig.plant.position - before > 1e-3
    assert rig.plant.velocity > 0.0


def test_torque_loop_switches_on_and_off_bumplessly():
    friction = JointFriction(module_friction("mrr2"))
    rig = Rig(friction=friction)
    rig.plant.external_torque = lambda position, time: -20.0 * rig.plant.velocity
    rig.step(0.3, host=lambda: rig.command(Mode.TORQUE, 25.0))
    before = rig.fw.motor_torque
    rig.step(0.001, host=lambda: rig.command(Mode.TORQUE, 25.0, 0.0, 1))
    assert rig.fw.torque_loop
    step = rig.fw.config.torque_loop_gain * DT * 25.0  # at most one cycle of the integral
    assert abs(rig.fw.motor_torque - before) <= step
    rig.step(0.3, host=lambda: rig.command(Mode.TORQUE, 25.0, 0.0, 1))
    looped = rig.fw.motor_torque
    assert looped > before + 3.0  # the loop took up the friction
    rig.step(0.001, host=lambda: rig.command(Mode.TORQUE, 25.0, 0.0, 0))
    assert not rig.fw.torque_loop
    # switching it off keeps the torque, too: the reference starts there and slews back to
    # the open-loop command at the module's torque rate limit
    slew = rig.fw.config.torque_rate_limit * DT
    assert abs(rig.fw.motor_torque - looped) <= slew + 1e-9
    # and a fresh TORQUE entry starts open loop (OFF brakes, then TORQUE again)
    rig.step(0.01, host=lambda: rig.command(Mode.OFF))
    rig.step(0.01, host=lambda: rig.command(Mode.TORQUE, 0.0))
    assert not rig.fw.torque_loop


def test_over_torque_needs_a_persistent_overload_not_a_one_cycle_spike():
    rig = Rig()
    rig.step(0.02, host=lambda: rig.command(Mode.TORQUE, 0.0))
    limit = rig.fw.config.over_torque_factor * rig.fw.config.rated_torque

    def sense(output_torque: float, cycles: int) -> None:
        # the truth the firmware senses, cycle by cycle (the sensor noise rides on it)
        for _ in range(cycles):
            rig.command(Mode.TORQUE, 0.0)
            rig.fw.control(rig.t, JointMeasurement(0.0, 0.0, output_torque))
            rig.t += DT

    sense(1.5 * limit, 2)  # an impact: two cycles of an acceleration spike in the reading
    sense(0.0, 20)
    assert rig.fw.mode is Mode.TORQUE and rig.fw.fault_code == FaultCode.NONE
    sense(1.5 * limit, 10)  # the same reading, sustained: an overload
    assert rig.fw.mode is Mode.FAULT and rig.fw.fault_code == FaultCode.OVER_TORQUE


def test_encoder_is_quantised():
    rig = Rig()
    rig.step(0.5, host=lambda: rig.command(Mode.TORQUE, 3.0))
    resolution = rig.fw.config.encoder_resolution
    assert resolution <= 1e-5
    for _, state in rig.of(Frame.STATE)[-50:]:
        counts = state["position"] / resolution
        assert abs(counts - round(counts)) < 0.2  # 1 urad wire resolution vs 6 urad counts
    assert rig.fw.position != rig.plant.position


def test_commands_feed_watchdog_and_silence_trips_it():
    rig = Rig()
    rig.step(0.3, host=lambda: rig.command(Mode.POSITION, 0.1))
    assert rig.last(Frame.STATUS)["mode"] == Mode.POSITION
    silent_from = rig.t
    rig.step(0.2)  # host silent
    emcy = rig.of(Frame.EMCY)
    assert len(emcy) == 1
    trip_time, signals = emcy[0]
    assert signals["fault_code"] == FaultCode.HOST_WATCHDOG
    assert signals["status"] & Flag.HOLDING
    assert signals["status"] & Flag.WATCHDOG_TRIPPED
    assert not signals["status"] & Flag.BRAKE_ENGAGED
    assert 0.050 <= trip_time - silent_from <= 0.053
    assert signals["detail"] >= 50
    held = rig.plant.position
    rig.step(0.2)
    assert rig.plant.position == pytest.approx(held, abs=1e-3)  # holding with the motor
    assert rig.fw.flags & Flag.HOLDING
    rig.step(0.4)  # hold time 0.5 s after the trip has passed
    status = rig.last(Frame.MODULE_HEARTBEAT)
    assert status["mode"] == Mode.FAULT
    assert status["status"] & Flag.BRAKE_ENGAGED
    assert not status["status"] & Flag.HOLDING
    assert rig.fw.motor_torque == 0.0
    braked_at = next(
        t for t, s in rig.of(Frame.STATUS) if t > trip_time and s["status"] & Flag.BRAKE_ENGAGED
    )
    assert braked_at - trip_time == pytest.approx(rig.fw.config.hold_time, abs=0.002)


def test_the_brake_takes_the_held_torque_over_in_a_ramp_but_a_fault_cuts_the_motor_at_once():
    """When the watchdog's hold time runs out the motor's torque ramps to zero over
    brake_handover_time while the brake takes the load (before, it dropped to zero in one step,
    a jolt at the knob of a door the arm held); a fault still stops the motor at once."""
    rig = Rig()
    rig.plant.external_torque = -8.0  # a load the joint holds against
    rig.step(0.3, host=lambda: rig.command(Mode.POSITION, 0.0))
    rig.step(0.05 + rig.fw.config.hold_time - 0.02)  # silent: trips and holds
    assert rig.fw.flags & Flag.HOLDING
    held = rig.plant.position
    torques, braked = [], []
    for i in range(120):
        rig.step(DT)
        torques.append(rig.fw.motor_torque)
        if rig.fw.flags & Flag.BRAKE_ENGAGED:
            braked.append(i)
    assert braked, "the brake engaged"
    span = round(rig.fw.config.brake_handover_time / DT)
    start = braked[0]
    assert start >= 1  # the loop began while it still held
    carried = torques[start - 1]
    assert carried == pytest.approx(8.0, abs=0.5)
    ramp = torques[start - 1 : start + span]  # from the last held torque on
    steps = [a - b for a, b in itertools.pairwise(ramp)]
    assert max(steps) < 2.0 * carried / span  # no step bigger than twice the ramp's slope
    assert all(tau == 0.0 for tau in torques[start + span :])
    assert rig.plant.position == pytest.approx(held, abs=1e-4)  # the brake holds it
    # a fault: the motor stops in the same cycle
    fault = Rig()
    fault.plant.external_torque = -8.0
    fault.step(0.3, host=lambda: fault.command(Mode.POSITION, 0.0))
    assert abs(fault.fw.motor_torque) > 5.0
    fault.fw.inject_fault()
    fault.step(DT)
    assert fault.fw.motor_torque == 0.0


def test_a_command_out_of_the_hosts_sequence_is_refused_and_two_in_a_row_resync():
    """Garbage or a second sender's COMMAND (the fault campaign's bus garbage drove joints
    with rated torque for a cycle at a time) is not applied unless its number follows the
    host's stream; a host that restarts, or a dropped frame, costs one cycle."""
    rig = Rig()
    rig.step(0.2, host=lambda: rig.command(Mode.POSITION, 0.0))
    assert rig.fw.mode is Mode.POSITION
    target = rig.fw.position_target

    def forged(sequence: int, mode=Mode.TORQUE, setpoint=30.0, reference=None) -> None:
        if reference is None:  # names the newest STATE: only the sequence gives it away
            reference = rig.fw._state_sequence
        signals = {"mode": int(mode), "sequence": sequence, "state_reference": reference,
                   "feedforward_torque": 0.0}  # fmt: skip
        if mode is Mode.TORQUE:
            signals |= {"torque_setpoint": setpoint, "torque_loop": 0, "rest_leak": 0}
        else:
            signals["position_setpoint"] = setpoint
        rig.send(Frame.COMMAND, **signals)

    refused = rig.fw.counters.rx_out_of_sequence
    forged((rig.seq + 7) % 64)  # not the next number: refused
    forged((rig.seq + 20) % 64, Mode.POSITION, 1.5)
    assert rig.fw.mode is Mode.POSITION and rig.fw.position_target == target
    assert rig.fw.counters.rx_out_of_sequence == refused + 2
    rig.step(0.01, host=lambda: rig.command(Mode.POSITION, 0.0))  # the host's stream goes on
    assert rig.fw.mode is Mode.POSITION and rig.fw.counters.rx_out_of_sequence == refused + 2
    # a forged frame with the next number but naming a STATE it never sent recently: refused
    stale = rig.fw.counters.rx_stale_reference
    forged((rig.seq + 1) % 64, reference=(rig.fw._state_sequence + 1) % 256)  # 255 STATEs old
    assert rig.fw.mode is Mode.POSITION and rig.fw.counters.rx_stale_reference == stale + 1
    rig.seq = (rig.seq + 1) % 64  # that number was taken for the sequence
    # a forged frame with the lucky number and a recent STATE gets through both checks, but
    # names a new mode, which needs a second COMMAND: not entered, and the host's next undoes it
    unconfirmed = rig.fw.counters.rx_mode_unconfirmed
    forged((rig.seq + 1) % 64)
    assert rig.fw.mode is Mode.POSITION and rig.fw.position_target == target
    assert rig.fw.counters.rx_mode_unconfirmed == unconfirmed + 1
    rig.command(Mode.POSITION, 0.0)  # a repeat of the forged number: refused
    rig.command(Mode.POSITION, 0.0)  # follows the refused one: taken
    assert rig.fw.mode is Mode.POSITION
    # one naming the present mode is applied, and undone by the host's next COMMAND
    forged((rig.seq + 1) % 64, Mode.POSITION, 0.7)
    assert rig.fw.position_target == pytest.approx(0.7)
    rig.command(Mode.POSITION, 0.0)
    rig.command(Mode.POSITION, 0.0)
    assert rig.fw.position_target == pytest.approx(target)
    # a host that starts again elsewhere in the numbering is taken from its second COMMAND
    rig.seq = (rig.seq + 30) % 64
    rig.command(Mode.POSITION, 0.0)
    assert rig.fw.counters.rx_out_of_sequence == refused + 5
    rig.command(Mode.POSITION, 0.0)
    rig.step(0.05, host=lambda: rig.command(Mode.POSITION, 0.0))
    assert rig.fw.counters.rx_out_of_sequence == refused + 5
    # after a watchdog timeout without any COMMAND, the first one starts a new stream
    fresh = Rig()
    fresh.seq = 40
    fresh.step(0.01, host=lambda: fresh.command(Mode.TORQUE, 1.0))
    assert fresh.fw.mode is Mode.TORQUE and fresh.fw.counters.rx_out_of_sequence == 0


@pytest.mark.parametrize(("watchdog", "taken"), [(0.05, False), (0.25, True)])
def test_a_command_naming_an_old_state_is_refused_by_three_watchdog_timeouts(watchdog, taken):
    """A COMMAND computed from a STATE 0.3 s old: refused under the default 50 ms watchdog
    (limit 150 ms), taken when the host asked for a 250 ms watchdog (limit 750 ms)."""
    rig = Rig(watchdog_timeout=watchdog)
    tick = itertools.count()

    def host() -> None:  # a 250 Hz host naming the newest STATE
        if next(tick) % 4 == 0:
            rig.command(Mode.POSITION, 0.0)

    rig.step(0.2, host=host)
    old = rig.fw._state_sequence
    rig.step(0.3, host=host)  # 75 STATEs later: the number is not reused yet
    refused = rig.fw.counters.rx_stale_reference
    rig.command(Mode.POSITION, 0.2, state_reference=old)
    assert rig.fw.counters.rx_stale_reference == refused + (0 if taken else 1)
    assert (rig.fw.position_target == pytest.approx(0.2)) is taken  # codec resolution 1e-6


def test_garbage_commands_never_keep_the_watchdog_of_a_silent_host_fed():
    rig = Rig()
    rig.step(0.2, host=lambda: rig.command(Mode.TORQUE, 0.5))
    rng = np.random.default_rng(22)

    def garbage() -> None:  # the host is gone; a COMMAND with a random number every 5 ms
        if round(rig.t / DT) % 5 == 0:
            rig.send(Frame.COMMAND, mode=int(Mode.TORQUE), sequence=int(rng.integers(64)),
                     state_reference=0, torque_setpoint=20.0, torque_loop=0, rest_leak=0,
                     feedforward_torque=0.0)  # fmt: skip

    rig.step(0.3, host=garbage)
    assert rig.fw.mode is Mode.FAULT and rig.fw.fault_code is FaultCode.HOST_WATCHDOG


def test_fault_refuses_commands_until_cleared():
    rig = Rig()
    rig.step(0.05, host=lambda: rig.command(Mode.TORQUE, 1.0))
    rig.fw.inject_fault()
    rig.step(0.01, host=lambda: rig.command(Mode.TORQUE, 1.0))
    assert rig.last(Frame.EMCY)["fault_code"] == FaultCode.INJECTED
    assert rig.last(Frame.STATUS)["mode"] == Mode.FAULT
    assert rig.fw.counters.rx_refused >= 5
    assert rig.fw.motor_torque == 0.0
    response = rig.request(Request.CLEAR_FAULT)
    assert response["result"] == Result.OK
    assert rig.last(Frame.EMCY)["fault_code"] == FaultCode.NONE
    assert rig.fw.mode is Mode.OFF
    rig.step(0.01, host=lambda: rig.command(Mode.TORQUE, 1.0))
    assert rig.fw.mode is Mode.TORQUE


def test_transition_table_is_enforced():
    for source, targets in COMMAND_TRANSITIONS.items():
        assert source not in targets
    assert COMMAND_TRANSITIONS[Mode.FAULT] == frozenset()
    assert Mode.POSITION not in COMMAND_TRANSITIONS[Mode.HOMING]


def test_position_setpoint_beyond_limits_is_clamped_and_flagged():
    rig = Rig(position_max=0.2)
    rig.step(1.0, host=lambda: rig.command(Mode.POSITION, 5.0))
    assert rig.last(Frame.STATE)["position"] == pytest.approx(0.2, abs=2e-3)
    assert rig.last(Frame.STATUS)["status"] & Flag.SETPOINT_CLAMPED


def test_limit_switch_blocks_torque_into_the_limit():
    rig = Rig(
        friction=JointFriction(module_friction("mrr2")),
        limit_switch_max=0.1,
        hard_limit_overtravel=0.5,
    )
    rig.step(1.0, host=lambda: rig.command(Mode.TORQUE, 25.0))
    status = rig.last(Frame.STATUS)
    assert status["status"] & Flag.LIMIT_POSITIVE
    assert status["motor_torque"] == 0.0
    assert rig.plant.position < 0.1 + 0.1  # coasts past the switch, friction stops it
    stopped = rig.plant.position
    rig.step(0.1, host=lambda: rig.command(Mode.TORQUE, 25.0))
    assert rig.plant.position == stopped
    # torque out of the limit is allowed
    rig.step(0.2, host=lambda: rig.command(Mode.TORQUE, -25.0))
    assert rig.last(Frame.STATUS)["motor_torque"] == pytest.approx(-25.0)


def test_hard_limit_faults_and_brakes():
    rig = Rig(limit_switch_max=0.1, hard_limit_overtravel=0.02)
    rig.plant.external_torque = 10.0  # the load drags the joint over the limit
    rig.step(1.0, host=lambda: rig.command(Mode.TORQUE, 0.0))
    emcy = rig.last(Frame.EMCY)
    assert emcy["fault_code"] == FaultCode.HARD_LIMIT
    assert emcy["status"] & Flag.BRAKE_ENGAGED
    assert rig.fw.mode is Mode.FAULT
    stopped = rig.plant.position
    rig.step(0.1, host=lambda: rig.command(Mode.TORQUE, 0.0))
    assert rig.plant.position == stopped


@pytest.mark.parametrize("start", [-0.3, 0.25])
def test_homing_finds_switch_and_sets_zero(start):
    # encoder powers up with a wrong zero: it reads truth - 0.7
    rig = Rig(position=start, power_up_offset=0.7, home_switch_position=0.05, home_position=0.05)
    rig.step(0.01, host=lambda: rig.send(Frame.HOST_HEARTBEAT, counter=0))
    assert rig.fw.position == pytest.approx(start - 0.7, abs=1e-5)
    response = rig.request(Request.HOME, codec.HOME_KEY)
    assert response["result"] == Result.OK
    assert rig.fw.mode is Mode.HOMING
    rig.step(8.0, host=lambda: rig.send(Frame.HOST_HEARTBEAT, counter=0))
    status = rig.last(Frame.STATUS)
    assert status["status"] & Flag.HOMED
    assert status["mode"] == Mode.POSITION
    # encoder now agrees with the truth: home_position was assigned at the switch edge
    assert rig.fw.position == pytest.approx(rig.plant.position, abs=2e-4)
    assert rig.plant.position == pytest.approx(0.05, abs=0.02)


def test_homing_refused_in_fault_and_commands_refused_while_homing():
    rig = Rig(home_switch_position=0.3)
    rig.request(Request.HOME, codec.HOME_KEY)
    rig.step(0.01, host=lambda: rig.command(Mode.TORQUE, 1.0))
    assert rig.fw.mode is Mode.HOMING
    assert rig.fw.counters.rx_refused > 0
    rig.fw.inject_fault(FaultCode.ENCODER)
    assert rig.request(Request.HOME, codec.HOME_KEY)["result"] == Result.REFUSED


def test_a_home_request_without_the_key_starts_no_motion():
    """Bus garbage with a HOME code in a REQUEST frame (the fault campaign sends such) is
    refused in every mode; the module goes on in its mode."""
    rig = Rig(home_switch_position=0.3)
    rig.step(0.05, host=lambda: rig.command(Mode.POSITION, 0.0))
    for argument in (0, 1, 0x47, 0xFF):
        assert rig.request(Request.HOME, argument)["result"] == Result.REFUSED
    assert rig.fw.mode is Mode.POSITION and rig.fw.counters.rx_refused_unsafe == 4
    assert rig.request(Request.HOME, codec.HOME_KEY)["result"] == Result.OK
    assert rig.fw.mode is Mode.HOMING


def test_a_mode_change_needs_two_commands_in_a_row():
    """The first COMMAND naming a new mode is remembered, the second enters it; STATUS keeps
    echoing the last COMMAND applied, whose mode it reports, in between."""
    rig = Rig()
    rig.step(0.05, host=lambda: rig.command(Mode.POSITION, 0.0))
    applied, unconfirmed = rig.seq, rig.fw.counters.rx_mode_unconfirmed
    rig.command(Mode.TORQUE, 0.5)
    assert rig.fw.mode is Mode.POSITION
    assert rig.fw.counters.rx_mode_unconfirmed == unconfirmed + 1
    rig.step(0.002)  # a STATUS goes out: the old mode, after the old COMMAND
    status = rig.last(Frame.STATUS)
    assert (status["mode"], status["command_sequence"]) == (Mode.POSITION, applied)
    rig.command(Mode.TORQUE, 0.5)
    assert rig.fw.mode is Mode.TORQUE and rig.fw.torque_setpoint == pytest.approx(0.5)
    # a new mode named once, then the present one again: nothing changes
    rig.command(Mode.OFF)
    rig.command(Mode.TORQUE, 0.5)
    rig.command(Mode.OFF)
    assert rig.fw.mode is Mode.TORQUE
    assert rig.fw.counters.rx_mode_unconfirmed == unconfirmed + 3
    rig.command(Mode.OFF)
    assert rig.fw.mode is Mode.OFF


def test_brake_requests():
    rig = Rig()
    assert rig.request(Request.SET_BRAKE, 0)["result"] == Result.OK
    assert not rig.fw.flags & Flag.BRAKE_ENGAGED
    assert rig.last(Frame.STATUS)["status"] & Flag.BRAKE_ENGAGED == 0
    assert rig.request(Request.SET_BRAKE, 1)["result"] == Result.OK
    assert rig.fw.flags & Flag.BRAKE_ENGAGED
    rig.step(0.01, host=lambda: rig.command(Mode.TORQUE, 0.0))
    assert rig.request(Request.SET_BRAKE, 1)["result"] == Result.REFUSED
    assert rig.request(99)["result"] == Result.UNKNOWN_REQUEST


def test_config_read_write():
    rig = Rig()
    rig.send(
        Frame.CONFIG_REQUEST,
        operation=int(Request.CONFIG_WRITE),
        token=5,
        parameter=int(Parameter.WATCHDOG_TIMEOUT),
        watchdog_timeout=0.1,
    )
    response = rig.last(Frame.RESPONSE)
    assert response["result"] == Result.OK
    assert response["watchdog_timeout"] == pytest.approx(0.1)
    assert rig.fw.config.watchdog_timeout == pytest.approx(0.1)
    rig.send(
        Frame.CONFIG_REQUEST,
        operation=int(Request.CONFIG_READ),
        token=6,
        parameter=int(Parameter.RATED_TORQUE),
        rated_torque=0.0,
    )
    assert rig.last(Frame.RESPONSE)["rated_torque"] == pytest.approx(40.0)
    rig.send(
        Frame.CONFIG_REQUEST,
        operation=int(Request.CONFIG_WRITE),
        token=7,
        parameter=int(Parameter.RATED_TORQUE),
        rated_torque=-5.0,
    )
    assert rig.last(Frame.RESPONSE)["result"] == Result.OUT_OF_RANGE
    assert rig.fw.config.rated_torque == pytest.approx(40.0)


def test_malformed_and_foreign_frames_are_counted_and_ignored():
    rig = Rig()
    rig.fw.receive(codec.arbitration_id(Frame.COMMAND, NODE), b"\x01", 0.0)
    rig.fw.receive(codec.arbitration_id(Frame.COMMAND, NODE + 1), bytes(8), 0.0)
    rig.fw.receive(0x7FF, bytes(8), 0.0)
    assert rig.fw.counters.rx_malformed == 1
    assert rig.fw.counters.rx_foreign == 2
    assert rig.fw.drain() == []


def test_injection_silent_and_corrupt():
    rig = Rig()
    rig.fw.injection.silent = True
    rig.step(0.2, host=lambda: rig.command(Mode.TORQUE, 0.0))
    assert rig.frames == []
    rig.fw.injection.silent = False
    rig.fw.injection.corrupt_probability = 0.5
    rig.step(0.2, host=lambda: rig.command(Mode.TORQUE, 0.0))
    assert rig.fw.counters.tx_corrupted > 50
    assert rig.bad_frames > 10


def test_streaming_state_period_and_heartbeat():
    rig = Rig(state_period=0.01, heartbeat_period=0.05)
    rig.step(0.5, host=lambda: rig.command(Mode.TORQUE, 0.0))
    states = rig.of(Frame.STATE)
    assert len(states) == pytest.approx(50, abs=2)
    assert len(rig.of(Frame.MODULE_HEARTBEAT)) == pytest.approx(10, abs=1)


def test_state_sequence_increments_and_command_sequence_echoed():
    rig = Rig()
    rig.step(0.05, host=lambda: rig.command(Mode.TORQUE, 0.0))
    statuses = [s for _, s in rig.of(Frame.STATUS)]
    gaps = {
        (b["state_sequence"] - a["state_sequence"]) & 0xFF for a, b in itertools.pairwise(statuses)
    }
    assert gaps == {1}
    assert statuses[-1]["command_sequence"] == rig.seq


def _switch_while_moving(first, second):
    """Move in ``first`` mode, switch to ``second`` bumplessly like the driver does."""
    rig = Rig(friction=JointFriction(module_friction("mrr2")))
    if first == Mode.POSITION:
        rig.step(0.6, host=lambda: rig.command(Mode.POSITION, 1.5))
    else:
        rig.step(0.6, host=lambda: rig.command(Mode.TORQUE, 18.0))
    assert abs(rig.plant.velocity) > 0.2
    before_state = rig.last(Frame.STATE)
    before_status = rig.last(Frame.STATUS)
    setpoint = before_status["motor_torque"] if second == Mode.TORQUE else before_state["position"]
    rig.step(0.002, host=lambda: rig.command(second, setpoint))  # entered on the second
    after_state = rig.last(Frame.STATE)
    assert rig.fw.mode is second
    return before_state, after_state


@pytest.mark.parametrize(
    ("first", "second"),
    [(Mode.POSITION, Mode.TORQUE), (Mode.TORQUE, Mode.POSITION)],
)
def test_mode_switch_while_moving_is_bumpless(first, second):
    before, after = _switch_while_moving(first, second)
    assert abs(after["torque"] - before["torque"]) <= 1.0
    assert abs(after["position"] - before["position"]) <= 1e-3 + abs(before["velocity"]) * 0.002


def test_invalid_node_id_rejected():
    with pytest.raises(codec.InvalidNodeId if hasattr(codec, "InvalidNodeId") else ProtocolError):
        ModuleFirmware(firmware_config("mrr2", 0))
    assert math.isfinite(firmware_config("large", 1).rated_torque)


PERIOD = 0.004  # the host's cycle in the age tests, s (250 Hz)


def _cycles_with_numbers(rig, cycles, reference_of):
    """Run ``cycles`` host cycles of 4 ms; each sends a COMMAND whose state_reference is
    ``reference_of(i, numbers)``, with ``numbers[j]`` the number of the STATE that answered
    COMMAND j (from the STATUS right after it). Returns ``numbers``."""
    numbers: list[int] = []
    for i in range(cycles):
        rig.command(Mode.TORQUE, 0.0, state_reference=reference_of(i, numbers))
        numbers.append(rig.last(Frame.STATUS)["state_sequence"])
        rig.step(PERIOD)
    return numbers


def _enter_unmeasured(rig):
    """Enter TORQUE, then forget the entry's own ages: the tests measure their cycles only."""
    rig.enter(Mode.TORQUE)
    rig.step(PERIOD)
    rig.fw.ages.clear()
    rig.fw.age_counts.clear()
    rig.fw.age_samples = 0


@pytest.mark.parametrize("k", [1, 2, 5, 25])
def test_a_command_naming_a_state_k_periods_old_measures_k_periods(k):
    """The module's sensor-to-actuation age is now minus the sampling of the STATE named.

    The STATE answering COMMAND j holds the values sampled at the last 1 kHz tick before it
    (1 ms before the COMMAND in this rig); COMMAND i names the STATE of COMMAND i - k, so
    its age is k periods plus that 1 ms.
    """
    rig = Rig()
    rig.step(0.01)
    warmup = 30
    _cycles_with_numbers(rig, warmup + 200, lambda i, numbers: numbers[i - k] if i >= k else 0)
    # the first k COMMANDs name STATE 0, which this module never sent: refused; the next one
    # names TORQUE for the first time and is not applied (entered on the second): no sample
    assert rig.fw.age_samples == warmup + 200 - k - 1
    ages = np.array(rig.fw.ages)
    assert ages == pytest.approx(k * PERIOD + DT, abs=1e-9)
    figures = rig.fw.latency_figures()
    expected_ms = (k * PERIOD + DT) * 1e3
    for key in ("p50", "p99", "max"):
        assert figures[f"sensor_to_actuation_{key}_ms"] == pytest.approx(expected_ms, abs=1e-6)
    histogram = rig.fw.age_histogram()
    assert sum(histogram.values()) == rig.fw.age_samples


def test_age_percentiles_of_mixed_references():
    """Half the COMMANDs name the newest STATE, half one 3 periods old: p50 sits on the
    fresh one, p99 and max on the old one; a refused COMMAND measures nothing."""
    rig = Rig()
    rig.step(0.01)
    _enter_unmeasured(rig)
    _cycles_with_numbers(
        rig, 400, lambda i, numbers: numbers[i - (1 if i % 2 else 3)] if i >= 3 else 0
    )
    figures = rig.fw.latency_figures()
    assert figures["sensor_to_actuation_p50_ms"] == pytest.approx((PERIOD + DT) * 1e3)
    assert figures["sensor_to_actuation_p99_ms"] == pytest.approx((3 * PERIOD + DT) * 1e3)
    assert figures["sensor_to_actuation_max_ms"] == pytest.approx((3 * PERIOD + DT) * 1e3)
    rig.fw.inject_fault()
    before = rig.fw.age_samples
    rig.command(Mode.TORQUE, 0.0, state_reference=rig.last(Frame.STATUS)["state_sequence"])
    assert rig.fw.age_samples == before  # FAULT refuses the COMMAND: it is not applied


def test_before_any_command_the_figures_are_nan():
    rig = Rig()
    rig.step(0.01)
    figures = rig.fw.latency_figures()
    assert math.isnan(figures["sensor_to_actuation_p50_ms"])
    assert figures["sensor_to_actuation_samples"] == 0.0


def test_lean_cycle_sends_status_every_nth_state_and_at_once_on_a_change():
    rig = Rig()
    rig.step(0.01)
    rig.send(
        Frame.CONFIG_REQUEST,
        operation=int(Request.CONFIG_WRITE),
        token=9,
        parameter=int(Parameter.STATUS_INTERVAL),
        status_interval=4,
    )
    response = rig.last(Frame.RESPONSE)
    assert response["result"] == Result.OK and rig.fw.config.status_interval == 4
    rig.send(Frame.HOST_HEARTBEAT, counter=1)  # the host has a STATE to name
    rig.frames.clear()
    for _ in range(40):
        rig.command(Mode.TORQUE, 0.0)
        rig.step(PERIOD)
    states, statuses = rig.of(Frame.STATE), rig.of(Frame.STATUS)
    assert len(states) == 40
    # the entry OFF -> TORQUE (on the second COMMAND) changed the mode and released the
    # brake: a STATUS at once with the second STATE, then one after every 4th STATE (the 6th,
    # 10th, ..., 38th)
    assert len(statuses) == 10
    assert statuses[0][0] == states[1][0] and statuses[0][1]["mode"] == Mode.TORQUE
    numbers = [s["state_sequence"] for _, s in statuses]
    assert {(b - a) & 0xFF for a, b in itertools.pairwise(numbers)} == {4}
    # a fault: EMCY and STATUS at once, between two STATEs
    rig.frames.clear()
    rig.fw.inject_fault()
    rig.step(0.001)
    kinds = [d.frame for _, d in rig.frames]
    assert Frame.STATUS in kinds and Frame.EMCY in kinds and Frame.STATE not in kinds
    assert rig.last(Frame.STATUS)["mode"] == Mode.FAULT
    # a STATUS on a change repeats the newest STATE's number
    assert rig.last(Frame.STATUS)["state_sequence"] == rig.fw._state_sequence
    rig.send(
        Frame.CONFIG_REQUEST,
        operation=int(Request.CONFIG_WRITE),
        token=10,
        parameter=int(Parameter.STATUS_INTERVAL),
        status_interval=0,
    )
    assert rig.last(Frame.RESPONSE)["result"] == Result.OUT_OF_RANGE


def test_histogram_figures_text_and_merge():
    from mrr_sim.module_firmware import (
        format_histogram,
        histogram_figures,
        merge_histograms,
        parse_histogram,
    )

    a, b = {40: 600, 41: 300}, {41: 99, 120: 1}
    merged = merge_histograms([a, b])
    assert merged == {40: 600, 41: 399, 120: 1}
    assert parse_histogram(format_histogram(merged)) == merged
    figures = histogram_figures(merged, 1e-4)
    assert figures["sensor_to_actuation_p50_ms"] == pytest.approx(4.1)
    assert figures["sensor_to_actuation_p99_ms"] == pytest.approx(4.2)
    assert figures["sensor_to_actuation_max_ms"] == pytest.approx(12.1)
    assert math.isnan(histogram_figures({})["sensor_to_actuation_p50_ms"])
    # the firmware's own histogram agrees with its window
    rig = Rig()
    rig.step(0.01)
    _cycles_with_numbers(rig, 50, lambda i, numbers: numbers[i - 2] if i >= 2 else 0)
    binned = histogram_figures(rig.fw.age_histogram())
    exact = rig.fw.latency_figures()
    for key in ("p50", "p99", "max"):
        name = f"sensor_to_actuation_{key}_ms"
        assert 0.0 <= binned[name] - exact[name] <= 0.1 + 1e-9
