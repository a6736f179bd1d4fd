"""Emulated firmware of one MRR joint module (thesis ch. 2.1.1, Fig. 2-3).

The layers of the DSP firmware map onto this class:

- communication: CAN frames in and out, encoded and decoded through the DBC
  (``mrr_protocol.codec``);
- command interpreter: :meth:`ModuleFirmware.receive` decodes host frames, picks the working
  mode through :data:`COMMAND_TRANSITIONS` and answers with STATE/STATUS frames;
- action: homing to the homing switch, limit switches and hard limits, brake, the module
  watchdog;
- execution: :meth:`ModuleFirmware.control` runs the 1 kHz position loop (rate-limited
  profile + PID) or the torque loop and returns the motor torque and brake command;
- sensing: encoder quantisation and offset, output torque sensor noise, motor current.

The firmware never integrates dynamics: a :class:`~mrr_sim.joint_plant.Plant` does (the
standalone :class:`~mrr_sim.joint_plant.JointPlant`, or the PyBullet sim). One cycle is::

    actuation = firmware.control(now, plant.measure())
    plant.apply(actuation.motor_torque, actuation.brake_engaged)
    plant.step(dt)
    for arbitration_id, data in firmware.drain(): bus.send(...)
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from mrr_model.modules import module_class
from mrr_model.quantiles import nearest_rank
from mrr_protocol.codec import FaultCode, Frame, Mode, Parameter, Request, Result
from mrr_protocol.exceptions import ProtocolError

from mrr_protocol import codec
from mrr_sim.joint_plant import JointMeasurement

#: While stuck, the torque loop integrates (at its rest gain) only the part of the filtered
#: error beyond this many standard deviations of the torque sensor's noise: the sensor's noise
#: and the few hundredths of a N·m by which a host's estimate of the load misses it then do
#: not walk x across the friction band (a creep that TORQUE -> POSITION had to stop).
REST_BAND_SIGMAS = 2.0
#: Time constant of the first-order filter on the torque loop's error while stuck, s (one
#: cycle): the noise on the filtered error is 0.58 of the sensor's, so the band lies 3.5 of its
#: deviations out and the noise's tails no longer walk x (on the raw error an offset of 0.06
#: N·m still did); a reversal's several N·m cross the band within a cycle. At 5 ms the lag
#: raised the lightest door's internal peak force to 2.4 N (``knob_force_study.py``).
REST_ERROR_FILTER_TIME = 0.001


#: Modes a COMMAND frame may switch to, from each mode (HOMING is entered by a HOME request,
#: FAULT by the firmware itself and left only by CLEAR_FAULT). Switching to the same mode is
#: always allowed. HOMING may be aborted to OFF.
COMMAND_TRANSITIONS: dict[Mode, frozenset[Mode]] = {
    Mode.OFF: frozenset({Mode.POSITION, Mode.TORQUE}),
    Mode.POSITION: frozenset({Mode.OFF, Mode.TORQUE}),
    Mode.TORQUE: frozenset({Mode.OFF, Mode.POSITION}),
    Mode.HOMING: frozenset({Mode.OFF}),
    Mode.FAULT: frozenset(),
}

#: Modes in which a HOME request is accepted.
HOMING_ALLOWED_FROM = frozenset({Mode.OFF, Mode.POSITION, Mode.TORQUE})

#: Modes in which the motor is powered (the watchdog is armed in these).
ACTIVE_MODES = frozenset({Mode.POSITION, Mode.TORQUE, Mode.HOMING})


class Flag(enum.IntFlag):
    """Module status bits (= ``ModuleState.STATUS_*`` bits 0..6)."""

    BRAKE_ENGAGED = 1
    HOMED = 2
    LIMIT_POSITIVE = 4
    LIMIT_NEGATIVE = 8
    WATCHDOG_TRIPPED = 16
    HOLDING = 32
    SETPOINT_CLAMPED = 64


#: The same bits as plain ints: the 1 kHz loop avoids the cost of enum arithmetic.
FLAG_BRAKE_ENGAGED = int(Flag.BRAKE_ENGAGED)
FLAG_HOMED = int(Flag.HOMED)
FLAG_LIMIT_POSITIVE = int(Flag.LIMIT_POSITIVE)
FLAG_LIMIT_NEGATIVE = int(Flag.LIMIT_NEGATIVE)
FLAG_WATCHDOG_TRIPPED = int(Flag.WATCHDOG_TRIPPED)
FLAG_HOLDING = int(Flag.HOLDING)
FLAG_SETPOINT_CLAMPED = int(Flag.SETPOINT_CLAMPED)


@dataclass(frozen=True)
class Actuation:
    """What the execution layer drives: motor torque τ_m (N·m, output side) and the brake."""

    motor_torque: float
    brake_engaged: bool


@dataclass
class FirmwareConfig:
    """Configuration of one emulated module. Positions in rad (joint side), torques in N·m.

    Limit switches, homing switch and hard-limit positions are physical: they are given in the
    plant's true coordinates. ``position_min``/``position_max`` are the firmware's setpoint
    limits in its own (encoder) coordinates.
    """

    node_id: int
    rated_torque: float  # N·m, the module class's (module_classes.yaml)
    rotor_inertia: float  # kg·m², J_m at the output: the torque loop leaves it to the joint
    position_min: float = -math.radians(120.0)
    position_max: float = math.radians(120.0)
    velocity_limit: float = 1.5
    acceleration_limit: float = 6.0
    torque_rate_limit: float = 3000.0  # N·m/s, slew of the torque-mode reference
    torque_loop_gain: float = 600.0  # 1/s, integral gain of the torque-sensor loop (torque_loop)
    torque_loop_leak_time: float = 0.3  # s: at rest the loop's integral decays with this
    torque_loop_rest_velocity: float = 1e-3  # rad/s: below this the joint counts as at rest
    torque_loop_rest_gain: float = 3000.0  # 1/s, the integral gain while stuck (no rest_leak)
    torque_loop_rest_dwell: float = 0.005  # s below the rest velocity before it counts as stuck
    watchdog_timeout: float = 0.050
    hold_time: float = 0.500
    # s: when the brake engages from an active hold (the hold time ran out, OFF commanded, a
    # SET_BRAKE), the motor keeps its torque and ramps it to zero over this long while the
    # brake takes the load, as servo drives delay the power stage's disable behind the brake.
    # A motor cut at once dropped the carried torque onto the brake in one step: a 45 N jolt
    # at the knob of a door the arm held (the fault campaign). A fault stops the motor at once.
    brake_handover_time: float = 0.050
    # s: a COMMAND is taken only when the STATE it names (state_reference) was sampled at most
    # this long ago (0: three watchdog timeouts, 150 ms by default): a host computing from
    # states this old is not in control, and a forged or garbage COMMAND rarely names a recent
    # STATE (PROTOCOL.md, "Plausibility")
    reference_max_age: float = 0.0
    state_period: float = 0.0  # 0: reply to every host frame
    heartbeat_period: float = 0.100
    status_interval: int = 1  # STATUS after every Nth STATE (and at once on a change)
    control_period: float = 0.001
    # position loop (PID on the rate-limited profile)
    kp: float = 1500.0  # N·m/rad
    ki: float = 6000.0  # N·m/(rad·s)
    kd: float = 80.0  # N·m·s/rad
    velocity_filter_time: float = 0.003  # s, first-order filter of the differentiated encoder
    # sensing
    encoder_resolution: float = 2.0 * math.pi / 2**20  # rad per count (≈ 6.0e-6)
    torque_noise: float = 0.05  # N·m, standard deviation of the torque sensor
    current_noise: float = 0.005  # A
    torque_per_amp: float = 6.0  # N·m of output torque per A of motor current
    power_up_offset: float = 0.0  # encoder reads truth - offset before homing
    # physical switches and stops (truth coordinates)
    limit_switch_min: float = -math.radians(122.0)
    limit_switch_max: float = math.radians(122.0)
    hard_limit_overtravel: float = math.radians(3.0)
    home_switch_position: float = 0.0
    home_position: float = 0.0  # joint coordinate assigned at the homing switch edge
    homing_velocity: float = 0.2
    over_torque_factor: float = 1.6  # FAULT_OVER_TORQUE above this times the rating ...
    over_torque_time: float = 0.005  # ... for this long, s (a one-sample transient does not)


#: Per module class: motor constant and loop tuning. The rating and the rotor inertia are the
#: description's (``module_classes.yaml``, through :func:`mrr_model.modules.module_class`).
#: The large module is the thesis's 150 N·m base joint (2.2.2; -1.5 A compensated about
#: 28.7 N·m, so ~20 N·m/A at the output).
MODULE_TYPES: dict[str, dict[str, float]] = {
    "large": {
        "torque_per_amp": 20.0,
        "kp": 4000.0,
        "ki": 16000.0,
        "kd": 250.0,
        "velocity_limit": 1.0,
        "acceleration_limit": 4.0,
        "torque_noise": 0.1,
    },
    "mrr2": {
        "torque_per_amp": 6.0,
        "kp": 1500.0,
        "ki": 6000.0,
        "kd": 80.0,
        "velocity_limit": 1.5,
        "acceleration_limit": 6.0,
        "torque_noise": 0.05,
    },
}


def firmware_config(module_type: str, node_id: int, **overrides: float) -> FirmwareConfig:
    """A :class:`FirmwareConfig` for ``module_type`` ("large" or "mrr2") with overrides."""
    if module_type not in MODULE_TYPES:
        raise KeyError(f"unknown module type '{module_type}'; known: {sorted(MODULE_TYPES)}")
    facts = module_class(module_type)
    described = {"rated_torque": facts.rated_torque, "rotor_inertia": facts.rotor_inertia}
    settings: dict[str, Any] = {**described, **MODULE_TYPES[module_type], **overrides}
    return FirmwareConfig(node_id=node_id, **settings)


class _HomingPhase(enum.Enum):
    LEAVE_SWITCH = "leave"  # switch active at start: move negative until it releases
    SEEK_EDGE = "seek"  # move positive until the rising edge


@dataclass
class FirmwareCounters:
    """Frame counters of the module (diagnostics of the emulator)."""

    rx_frames: int = 0
    rx_malformed: int = 0
    rx_foreign: int = 0
    rx_refused: int = 0
    #: COMMANDs whose sequence did not follow the last one taken (not applied; see
    #: :meth:`ModuleFirmware._in_sequence`)
    rx_out_of_sequence: int = 0
    #: COMMANDs naming a STATE older than reference_max_age, or one never sent (not applied)
    rx_stale_reference: int = 0
    #: COMMANDs naming a new mode that the one before did not name (remembered, not entered;
    #: see :meth:`ModuleFirmware._on_command`)
    rx_mode_unconfirmed: int = 0
    #: HOME requests without :data:`codec.HOME_KEY`
    rx_refused_unsafe: int = 0
    tx_frames: int = 0
    tx_corrupted: int = 0
    tx_dropped: int = 0


#: Sensor-to-actuation ages kept for the percentiles of :meth:`ModuleFirmware.latency_figures`.
AGE_WINDOW = 5000
#: Width of one bin of the cumulative age histogram (:meth:`ModuleFirmware.age_histogram`), s.
AGE_BIN = 0.0001


def percentile(ordered: list[float], q: float) -> float:
    """The ``q`` quantile (0..1) of an ascending list: the sample at rank ``q * n`` (NaN: none)."""
    if not ordered:
        return math.nan
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def window_figures(ages: np.ndarray) -> tuple[float, float, float]:
    """(p50, p99, max) of ``ages`` as :func:`percentile` takes them from the sorted list, s.

    Selected in numpy (:func:`mrr_model.quantiles.nearest_rank`), not ``sorted()``: sorting
    the arm's 30,000 ages held the interpreter lock for 3.8 ms (idle host) to 14 ms (loaded)
    at a time, and the sim's physics thread, which answers the host every 1 ms, stalled behind
    its 1 Hz diagnostics.
    """
    p50, p99, top = nearest_rank(ages, (0.50, 0.99, 1.0))
    return p50, p99, top


def histogram_figures(counts: dict[int, int], bin_width: float = AGE_BIN) -> dict[str, float]:
    """p50, p99 and max of ages binned ``bin_width`` s wide (bin i holds [i, i + 1) widths), ms.

    Each figure is the upper edge of its bin, so it is at most one bin above the true
    value. Keys as :meth:`ModuleFirmware.latency_figures`; NaN without samples.
    """
    total = sum(counts.values())
    out = {"sensor_to_actuation_samples": float(total)}
    names = (("p50", 0.50), ("p99", 0.99), ("max", 1.0))
    if total == 0:
        out.update({f"sensor_to_actuation_{name}_ms": math.nan for name, _ in names})
        return out
    ordered = sorted(counts.items())
    for name, q in names:
        rank = total - 1 if q >= 1.0 else min(total - 1, int(q * total))
        seen = 0
        for index, count in ordered:
            seen += count
            if seen > rank:
                out[f"sensor_to_actuation_{name}_ms"] = (index + 1) * bin_width * 1e3
                break
    return out


def format_histogram(counts: dict[int, int]) -> str:
    """A histogram as text for a /diagnostics value: ``"<bin index>:<count> ..."``."""
    return " ".join(f"{index}:{count}" for index, count in sorted(counts.items()))


def parse_histogram(text: str) -> dict[int, int]:
    """The inverse of :func:`format_histogram`.

    Raises:
        ValueError: the text is not one.
    """
    counts: dict[int, int] = {}
    for item in text.split():
        index, count = item.split(":")
        counts[int(index)] = counts.get(int(index), 0) + int(count)
    return counts


def merge_histograms(histograms: list[dict[int, int]]) -> dict[int, int]:
    """The sum of several histograms (e.g. of every module of an arm)."""
    merged: dict[int, int] = {}
    for histogram in histograms:
        for index, count in histogram.items():
            merged[index] = merged.get(index, 0) + count
    return merged


@dataclass
class FaultInjection:
    """Test hooks: silence the module, corrupt or drop its frames (raise a fault: inject_fault)."""

    silent: bool = False
    corrupt_probability: float = 0.0
    drop_probability: float = 0.0
    counters: FirmwareCounters = field(default_factory=FirmwareCounters)


class ModuleFirmware:
    """Firmware model of one joint module.

    Args:
        config: module configuration.
        rng: random generator for sensor noise and corruption (seed it in tests).
    """

    def __init__(self, config: FirmwareConfig, rng: np.random.Generator | None = None) -> None:
        self.config = config
        self.node_id = config.node_id
        codec.arbitration_id(Frame.STATE, config.node_id)  # validates the node id
        self.rng = rng if rng is not None else np.random.default_rng(config.node_id)
        self.injection = FaultInjection()
        self.counters = self.injection.counters
        self.mode = Mode.OFF
        self.fault_code = FaultCode.NONE
        self.fault_detail = 0
        self.flags = FLAG_BRAKE_ENGAGED
        # the brake handover (FirmwareConfig.brake_handover_time): since when, from which torque
        self._handover_start: float | None = None
        self._handover_torque = 0.0
        self.offset = config.power_up_offset
        self._outbox: list[tuple[int, bytes]] = []
        self._now = 0.0
        self._last_host: float | None = None
        # the COMMAND stream (_in_sequence): when the last came, the last taken, the last refused
        self._last_command: float | None = None
        self._taken_sequence = 0
        self._refused_sequence: int | None = None
        # a mode change (from, to) named by the last COMMAND taken, awaiting the next one's
        # confirmation (_on_command); a change of mode by the module itself voids it
        self._pending_mode: tuple[Mode, Mode] | None = None
        self._trip_time = 0.0
        self._last_state_tx = -math.inf
        self._last_heartbeat_tx = -math.inf
        self._heartbeat_counter = 0
        self._state_sequence = 0
        self._command_sequence = 0
        # sensor-to-actuation age (PROTOCOL.md, COMMAND.state_reference): when the values of
        # each STATE sent were sampled, by STATE number; the ages measured, the last window of
        # them and a cumulative histogram (AGE_BIN wide bins) of all since start
        self._sample_time = 0.0
        self._state_sampled: list[float | None] = [None] * codec.STATE_SEQUENCE_MODULO
        self._states_since_status = 0
        self.ages: deque[float] = deque(maxlen=AGE_WINDOW)
        self.age_counts: dict[int, int] = {}
        self.age_samples = 0
        # setpoints from the host
        self.position_target = 0.0
        self.torque_setpoint = 0.0
        self.feedforward = 0.0
        # loop state
        self._ref_position = 0.0
        self._ref_velocity = 0.0
        self._integral = 0.0
        self._torque_ref = 0.0
        self.torque_loop = False  # COMMAND.torque_loop: track the output torque sensor
        self.rest_leak = False  # COMMAND.rest_leak: the loop's integral decays at rest
        self._rest_time = 0.0
        self._rest_error = 0.0  # the torque loop's filtered error while stuck, N·m
        self._torque_integral = 0.0  # x of the torque-sensor loop, N·m
        self._over_torque_since: float | None = None  # when |tau_s| went above the limit
        self.motor_torque = 0.0
        self._homing_phase = _HomingPhase.SEEK_EDGE
        self._last_reported_status: tuple[int, int, int] | None = None
        # sensed values (updated by control())
        self.position = 0.0
        self.velocity = 0.0
        self.acceleration = 0.0  # rad/s², difference of the filtered velocity
        self.torque = 0.0
        self.current = 0.0
        self._last_encoder: float | None = None
        self._truth_position = 0.0
        self._home_switch_was = False
        self._ref_hold = 0.0
        self._noise_block: list[float] = []
        self._noise_index = 0

    # ------------------------------------------------------------------ sensing layer
    def _noise(self) -> float:
        """One standard-normal sample (drawn from the seeded generator in blocks, for speed)."""
        if self._noise_index >= len(self._noise_block):
            self._noise_block = self.rng.standard_normal(1024).tolist()
            self._noise_index = 0
        value = self._noise_block[self._noise_index]
        self._noise_index += 1
        return value

    def _sense(self, truth: JointMeasurement) -> None:
        cfg = self.config
        dt = cfg.control_period
        counts = round((truth.position - self.offset) / cfg.encoder_resolution)
        encoder = counts * cfg.encoder_resolution
        if self._last_encoder is None:
            raw_velocity = truth.velocity
        else:
            raw_velocity = (encoder - self._last_encoder) / dt
        self._last_encoder = encoder
        alpha = dt / (cfg.velocity_filter_time + dt)
        last_velocity = self.velocity
        self.velocity += alpha * (raw_velocity - self.velocity)
        self.acceleration = (self.velocity - last_velocity) / dt
        self.position = encoder
        self.torque = truth.output_torque + cfg.torque_noise * self._noise()
        self.current = self.motor_torque / cfg.torque_per_amp + cfg.current_noise * self._noise()
        self._truth_position = truth.position
        flags = self.flags & ~(FLAG_LIMIT_POSITIVE | FLAG_LIMIT_NEGATIVE)
        if truth.position >= cfg.limit_switch_max:
            flags |= FLAG_LIMIT_POSITIVE
        if truth.position <= cfg.limit_switch_min:
            flags |= FLAG_LIMIT_NEGATIVE
        self.flags = flags

    @property
    def state_sequence(self) -> int:
        """The number of the newest STATE sent (what a host that keeps up names in a COMMAND)."""
        return self._state_sequence

    def home_switch_active(self) -> bool:
        """The homing switch: active on the positive side of ``home_switch_position`` (truth)."""
        return self._truth_position >= self.config.home_switch_position

    # ------------------------------------------------------------------ execution layer
    def control(self, now: float, truth: JointMeasurement) -> Actuation:
        """One 1 kHz firmware cycle: sense, supervise, run the active loop.

        Args:
            now: time, s (monotonic).
            truth: the plant's true joint state.

        Returns:
            Motor torque and brake command for the plant.
        """
        self._now = now
        self._sample_time = now
        self._sense(truth)
        self._supervise(now)
        cfg = self.config
        if self.mode is Mode.POSITION:
            tau = self._position_loop(self._clamp_target(self.position_target))
        elif self.mode is Mode.TORQUE:
            tau = self._torque_loop()
        elif self.mode is Mode.HOMING:
            tau = self._homing_loop()
        elif self.mode is Mode.FAULT and self.flags & FLAG_HOLDING:
            tau = self._position_loop(self._ref_hold)
        else:
            tau = 0.0
        rating = cfg.rated_torque
        if abs(tau) > rating:
            tau = math.copysign(rating, tau)
        # limit switches: never push further into an active limit
        if self.flags & FLAG_LIMIT_POSITIVE and tau > 0.0:
            tau = 0.0
        if self.flags & FLAG_LIMIT_NEGATIVE and tau < 0.0:
            tau = 0.0
        brake = bool(self.flags & FLAG_BRAKE_ENGAGED)
        self.motor_torque = self._handover(now) if brake else tau
        self._periodic_tx(now)
        return Actuation(self.motor_torque, brake)

    def _engage_brake(self) -> None:
        """Engage the brake and hand the motor's torque over to it (``brake_handover_time``)."""
        if not self.flags & FLAG_BRAKE_ENGAGED:
            self._handover_start = self._now
            self._handover_torque = self.motor_torque
        self.flags = (self.flags | FLAG_BRAKE_ENGAGED) & ~FLAG_HOLDING

    def _handover(self, now: float) -> float:
        """The motor torque while the brake engages: a linear ramp to zero, then none."""
        span = self.config.brake_handover_time
        if self._handover_start is None or span <= 0.0:
            return 0.0
        left = 1.0 - (now - self._handover_start) / span
        if left <= 0.0:
            self._handover_start = None
            return 0.0
        return self._handover_torque * left

    def _clamp_target(self, target: float) -> float:
        cfg = self.config
        clamped = min(max(target, cfg.position_min), cfg.position_max)
        if clamped != target:
            self.flags |= FLAG_SETPOINT_CLAMPED
        return clamped

    def _profile(self, target: float) -> None:
        """Rate-limited reference: |v| ≤ velocity_limit, |a| ≤ acceleration_limit."""
        cfg = self.config
        dt = cfg.control_period
        error = target - self._ref_position
        # velocity that still allows stopping at the target with the acceleration limit
        # (discrete-time form: v + (v - a dt) + ... stops within |error| at a per-step decrement)
        a_dt = cfg.acceleration_limit * dt
        v_stop = (
            a_dt * (math.sqrt(0.25 + 2.0 * abs(error) / (a_dt * dt)) - 0.5) if a_dt > 0 else 0.0
        )
        v_desired = math.copysign(min(cfg.velocity_limit, v_stop), error)
        dv = max(
            -cfg.acceleration_limit * dt,
            min(cfg.acceleration_limit * dt, v_desired - self._ref_velocity),
        )
        self._ref_velocity += dv
        step = self._ref_velocity * dt
        if abs(step) >= abs(error) and abs(self._ref_velocity) <= cfg.acceleration_limit * dt * 2:
            self._ref_position, self._ref_velocity = target, 0.0
        else:
            self._ref_position += step

    def _pid(self) -> float:
        cfg = self.config
        error = self._ref_position - self.position
        self._integral += cfg.ki * error * cfg.control_period
        limit = cfg.rated_torque
        self._integral = max(-limit, min(limit, self._integral))
        return (
            cfg.kp * error
            + cfg.kd * (self._ref_velocity - self.velocity)
            + self._integral
            + self.feedforward
        )

    def _position_loop(self, target: float) -> float:
        self._profile(target)
        return self._pid()

    def _torque_loop(self) -> float:
        """TORQUE: the rate-limited reference, open loop or tracked by the torque sensor.

        With ``torque_loop`` the motor torque is reference + x with dx/dt = k_t (reference -
        tau_s - J_r qdd), |x| <= the rating (PROTOCOL.md, COMMAND). Since tau_s = tau_m -
        tau_f - J_r qdd, that is dx/dt = k_t (tau_f - x): x observes the drive friction, and
        the output torque follows the reference with the rotor's inertia left to the joint.
        Leaving the inertia matters: a loop that also cancels J_r qdd is an integral loop
        around the rotor and whatever compliance follows it (J s^3 + B s^2 + K s + k K = 0,
        stable only while the damping B exceeds J k); against the DAUJ wrist's transmission
        it rang and stick-slipped.

        While the drive is stuck (below ``torque_loop_rest_velocity`` for
        ``torque_loop_rest_dwell``) the sensor reads the load whatever the motor does, so the
        loop is open there and integrates at ``torque_loop_rest_gain``: a reversal, where x
        must cross the whole friction band (+13.6 to -19.6 N·m on an MRR2 drive), takes a
        fifth of the time. At 600 1/s a DAUJ motor turning under the door's pull stayed stuck
        for about 0.1 s at each reversal and put 2.8 N of internal force on the knob of the
        lightest door (``knob_force_study.py --radius 1.0 --friction 12``); at 3000 1/s, 1.6 N.
        The dwell keeps a joint that creeps about zero speed (a PyBullet joint's friction
        motor) on the moving gain, where a high gain chatters; without rest_leak only
        (PASSIVE's leak sets its dead band from the moving gain). While stuck only the error
        filtered over :data:`REST_ERROR_FILTER_TIME`, and only its part beyond
        :data:`REST_BAND_SIGMAS` of the sensor's noise, moves x: on the whole error the noise
        alone random-walked x by about 5 N·m in a second and slipped a stuck MRR2 drive held at
        its breakaway torque by 0.75 mrad in 0.3 s, and the moving gain on the error inside the
        band integrated a host's 0.03-0.06 N·m estimate offset through the large module's
        breakaway within 2 s. The band costs the lightest door some of the gain (internal peak
        1.3 -> 1.6 N in the study with the band on the raw error and the moving gain inside it;
        1.9 N, p95 1.5 N, with neither), and a stuck drive does not answer a command within the
        band (0.2 N·m on the large module, 0.1 N·m on an MRR2): the loop's resolution at rest.
        """
        cfg = self.config
        wanted = self.torque_setpoint + self.feedforward
        if abs(wanted) > cfg.rated_torque:
            wanted = math.copysign(cfg.rated_torque, wanted)
            self.flags |= FLAG_SETPOINT_CLAMPED
        max_step = cfg.torque_rate_limit * cfg.control_period
        self._torque_ref += max(-max_step, min(max_step, wanted - self._torque_ref))
        if not self.torque_loop:
            return self._torque_ref
        x = self._torque_integral
        inertial = cfg.rotor_inertia * self.acceleration
        at_rest = abs(self.velocity) < cfg.torque_loop_rest_velocity
        self._rest_time = self._rest_time + cfg.control_period if at_rest else 0.0
        stuck = self._rest_time >= cfg.torque_loop_rest_dwell
        error = self._torque_ref - self.torque - inertial
        if stuck and not self.rest_leak:
            # The stuck drive holds whatever x stays below its breakaway and the sensor reads
            # the load whatever the motor does: the error carries no news of x. Integrating it
            # whole integrated the sensor's noise and any offset between the reference and the
            # load (the 0.03-0.06 N·m by which a host's 8-sample estimate misses it) until the
            # drive broke away, and a joint meant to stay put crept off at up to 0.06 rad/s
            # within 2 s. Only a filtered error beyond the sensor's noise band moves x, at the
            # rest gain: below the band a stuck drive stays stuck (the loop's resolution).
            alpha = cfg.control_period / (REST_ERROR_FILTER_TIME + cfg.control_period)
            self._rest_error += alpha * (error - self._rest_error)
            band = REST_BAND_SIGMAS * cfg.torque_noise
            excess = max(0.0, abs(self._rest_error) - band)
            x += (
                cfg.torque_loop_rest_gain
                * cfg.control_period
                * math.copysign(excess, self._rest_error)
            )
        else:
            self._rest_error = error
            x += cfg.torque_loop_gain * cfg.control_period * error
        if self.rest_leak and at_rest:
            # At rest the stuck drive holds whatever x pushes below its breakaway, and the
            # sensor cannot tell: x would keep the kinetic friction of the last motion pressed
            # into the drive, and noise on top of it creeps the joint (PASSIVE, released). The
            # leak lets x go; a persistent push e still breaks the joint away once about
            # gain * leak * e exceeds the drive's static friction.
            x -= x * cfg.control_period / cfg.torque_loop_leak_time
        limit = cfg.rated_torque
        self._torque_integral = max(-limit, min(limit, x))
        return self._torque_ref + self._torque_integral

    def _homing_loop(self) -> float:
        cfg = self.config
        active = self.home_switch_active()
        if self._homing_phase is _HomingPhase.LEAVE_SWITCH:
            velocity = -cfg.homing_velocity
            if not active:
                self._homing_phase = _HomingPhase.SEEK_EDGE
        else:
            velocity = cfg.homing_velocity * 0.5
            if active and not self._home_switch_was:
                self._finish_homing()
                self._home_switch_was = active
                return self._pid()
        self._home_switch_was = active
        dt = cfg.control_period
        dv = velocity - self._ref_velocity
        limit = cfg.acceleration_limit * dt
        self._ref_velocity += max(-limit, min(limit, dv))
        self._ref_position += self._ref_velocity * dt
        if self.flags & (FLAG_LIMIT_POSITIVE | FLAG_LIMIT_NEGATIVE):
            self._raise_fault(FaultCode.HARD_LIMIT, round(self._truth_position * 1e6))
            return 0.0
        return self._pid()

    def _finish_homing(self) -> None:
        cfg = self.config
        # the switch edge defines home_position: shift the encoder and every loop state with it
        shift = (self._truth_position - self.offset) - cfg.home_position
        shift_counts = round(shift / cfg.encoder_resolution) * cfg.encoder_resolution
        self.offset += shift_counts
        self.position -= shift_counts
        if self._last_encoder is not None:
            self._last_encoder -= shift_counts
        self._ref_position -= shift_counts
        self._ref_velocity = 0.0
        self.position_target = self.position
        self.flags |= FLAG_HOMED
        self.mode = Mode.POSITION

    # ------------------------------------------------------------------ action layer
    def _supervise(self, now: float) -> None:
        cfg = self.config
        if self.mode in ACTIVE_MODES and self._last_host is not None:
            silence = now - self._last_host
            if silence > cfg.watchdog_timeout:
                self._trip_watchdog(silence)
        holding = self.mode is Mode.FAULT and self.flags & FLAG_HOLDING
        if holding and now - self._trip_time >= cfg.hold_time:
            self._engage_brake()
        if self.mode in ACTIVE_MODES:
            hard_max = cfg.limit_switch_max + cfg.hard_limit_overtravel
            hard_min = cfg.limit_switch_min - cfg.hard_limit_overtravel
            if not hard_min <= self._truth_position <= hard_max:
                self._raise_fault(FaultCode.HARD_LIMIT, round(self.position * 1e6))
            elif abs(self.torque) > cfg.over_torque_factor * cfg.rated_torque:
                # The sensor reads tau_m - tau_f - J_m qdd: an impact's acceleration spike
                # shows in it for a cycle or two; an overload persists.
                if self._over_torque_since is None:
                    self._over_torque_since = now
                if now - self._over_torque_since >= cfg.over_torque_time - 1e-9:
                    self._raise_fault(FaultCode.OVER_TORQUE, round(self.torque * 100))
            else:
                self._over_torque_since = None
        else:
            self._over_torque_since = None

    def _trip_watchdog(self, silence: float) -> None:
        """Host silent: hold the measured position, brake after ``hold_time``, report why."""
        self.mode = Mode.FAULT
        self.fault_code = FaultCode.HOST_WATCHDOG
        self.fault_detail = round(silence * 1000.0)
        self._trip_time = self._now
        self._ref_hold = self.position
        self._ref_position = self.position
        self._ref_velocity = self.velocity
        self._integral = self.motor_torque - self.feedforward
        self.flags = (self.flags | FLAG_WATCHDOG_TRIPPED | FLAG_HOLDING) & ~FLAG_BRAKE_ENGAGED
        self._emit_emcy()
        self._emit_status()

    def _raise_fault(self, code: FaultCode, detail: int = 0) -> None:
        """Immediate safe stop: motor off, brake on."""
        self._handover_start = None
        self.mode = Mode.FAULT
        self.fault_code = code
        self.fault_detail = detail
        self.flags = (self.flags | FLAG_BRAKE_ENGAGED) & ~FLAG_HOLDING
        self._emit_emcy()
        self._emit_status()

    def inject_fault(self, code: FaultCode = FaultCode.INJECTED) -> None:
        """Test hook: the module reports ``code`` and stops as for a real fault."""
        self._raise_fault(code)

    def _enter(self, mode: Mode) -> None:
        """Bumpless entry: the position loop starts at the measured state, TORQUE at τ_m.

        POSITION's integral starts at the motor torque minus ``self.feedforward``, which the
        caller has set to the entering COMMAND's feed-forward.
        """
        if mode is Mode.POSITION:
            self._ref_position = self.position
            self._ref_velocity = self.velocity
            self._integral = self.motor_torque - self.feedforward
            self.flags &= ~FLAG_BRAKE_ENGAGED
        elif mode is Mode.TORQUE:
            self._torque_ref = self.motor_torque
            self._torque_integral = 0.0
            self.torque_loop = False
            self.flags &= ~FLAG_BRAKE_ENGAGED
        elif mode is Mode.HOMING:
            self._ref_position = self.position
            self._ref_velocity = self.velocity
            self._integral = self.motor_torque
            self.feedforward = 0.0
            self._homing_phase = (
                _HomingPhase.LEAVE_SWITCH if self.home_switch_active() else _HomingPhase.SEEK_EDGE
            )
            self._home_switch_was = self.home_switch_active()
            self.flags &= ~FLAG_BRAKE_ENGAGED
        elif mode is Mode.OFF:
            self._engage_brake()
        self.mode = mode

    # ------------------------------------------------------------------ command interpreter
    def receive(
        self, arbitration_id: int, data: bytes, now: float, is_extended_id: bool = False
    ) -> None:
        """Handle one frame seen on the bus (any node's; others are ignored).

        Replies are queued; fetch them with :meth:`drain`.
        """
        self._now = now
        try:
            frame, node_id = codec.split_id(arbitration_id, is_extended_id)
        except ProtocolError:
            self.counters.rx_foreign += 1
            return
        if node_id != self.node_id or frame not in codec.HOST_TO_MODULE:
            self.counters.rx_foreign += 1
            return
        try:
            decoded = codec.decode(arbitration_id, data, is_extended_id)
        except ProtocolError:
            self.counters.rx_malformed += 1
            return
        self.counters.rx_frames += 1
        signals = decoded.signals
        if frame is Frame.COMMAND:
            if not self._in_sequence(int(signals["sequence"]), now):
                self.counters.rx_out_of_sequence += 1
                return  # neither applied nor feeding the watchdog
            if not self._reference_recent(int(signals["state_reference"]), now):
                self.counters.rx_stale_reference += 1
                self._reply_state()  # a host that starts gets a STATE to name in its next
                return
            self._last_host = now
            self._on_command(signals)
            self._reply_state()
            return
        self._last_host = now
        if frame is Frame.HOST_HEARTBEAT:
            self._reply_state()
        elif frame is Frame.REQUEST:
            self._on_request(signals)
        elif frame is Frame.CONFIG_REQUEST:
            self._on_config(signals)

    def _in_sequence(self, sequence: int, now: float) -> bool:
        """Whether a COMMAND follows the host's stream (PROTOCOL.md, "Plausibility").

        The host numbers its COMMANDs (modulo 64). One is taken when its number is the next
        after the last one taken; when the module heard no COMMAND at all for a watchdog timeout
        (a host that starts, or starts again); or when it is the next after the last one refused
        (two in a row that follow each other: a host that restarted, or a frame the bus
        dropped, costs one cycle). A forged or garbage COMMAND is refused 63 times in 64, and
        one that gets through is undone by the host's next (which is then refused as a repeat,
        and the one after taken).
        """
        modulo = codec.COMMAND_SEQUENCE_MODULO
        last, candidate = self._taken_sequence, self._refused_sequence
        seen = self._last_command
        # no COMMAND at all (taken or refused) for a watchdog timeout: a stream that begins
        fresh = seen is None or now - seen > self.config.watchdog_timeout
        self._last_command = now
        if (
            fresh
            or sequence == (last + 1) % modulo
            or (candidate is not None and sequence == (candidate + 1) % modulo)
        ):
            self._taken_sequence, self._refused_sequence = sequence, None
            return True
        self._refused_sequence = sequence
        return False

    def _reference_recent(self, reference: int, now: float) -> bool:
        """Whether the STATE a COMMAND names is recent (``reference_max_age``).

        The limit follows the watchdog the host configured: a host that asks for a slow
        watchdog (a loaded machine) may also compute from older states.
        """
        sampled = self._state_sampled[reference % codec.STATE_SEQUENCE_MODULO]
        cfg = self.config
        limit = cfg.reference_max_age or 3.0 * cfg.watchdog_timeout
        return sampled is not None and now - sampled <= limit

    def _on_command(self, signals: dict) -> None:
        try:
            wanted = Mode(int(signals["mode"]))
        except ValueError:
            self._pending_mode = None
            self.counters.rx_refused += 1
            return
        entered = wanted is not self.mode
        if entered:
            if wanted not in COMMAND_TRANSITIONS[self.mode]:
                self._pending_mode = None
                self.counters.rx_refused += 1
                return
            if self._pending_mode != (self.mode, wanted):
                # Two in a row (PROTOCOL.md, "Mode changes are confirmed"): a new mode is
                # entered by the second of two consecutive COMMANDs that name it. This one is
                # remembered and otherwise ignored: the present mode goes on with its last
                # setpoints, and STATUS keeps echoing the COMMAND those came from, so the
                # host never sees a mode its COMMAND of that number did not name. A forged
                # frame that gets through the sequence and reference checks is undone by the
                # host's next COMMAND, which names the present mode.
                self._pending_mode = (self.mode, wanted)
                self.counters.rx_mode_unconfirmed += 1
                return
        self._pending_mode = None
        if entered:
            # The entry starts the new loop against the feed-forward this COMMAND carries:
            # POSITION's integral takes the motor torque minus it, so a feed-forward that
            # differs from the last mode's (PASSIVE sends none) is no torque step.
            self.feedforward = float(signals["feedforward_torque"])
            self._enter(wanted)
        self._command_sequence = int(signals["sequence"])
        self._note_age(int(signals["state_reference"]))
        self.feedforward = float(signals["feedforward_torque"])
        self.flags &= ~FLAG_SETPOINT_CLAMPED
        if wanted is Mode.POSITION:
            self.position_target = float(signals["position_setpoint"])
        elif wanted is Mode.TORQUE:
            self.torque_setpoint = float(signals["torque_setpoint"])
            loop = bool(signals.get("torque_loop", 0))
            self.rest_leak = loop and bool(signals.get("rest_leak", 0))
            if loop != self.torque_loop:
                # Bumpless both ways: switching the loop on keeps the motor torque (x starts at
                # the present motor torque minus the reference), off drops x into the reference.
                if loop and entered:
                    # Entering TORQUE with the loop (from POSITION, say): the loop's reference
                    # is an output torque, so it starts at the output torque the sensor reads,
                    # and the motor torque drops to it (x = 0). After a position move the drive
                    # is stuck with the position loop's torque pressed into its friction (35 N·m
                    # on the waist after the approach, at its 36.3 N·m breakaway), and none of
                    # it on the output. Starting the reference at that motor torque asked the
                    # output for it; keeping it in x left the drive at its breakaway, and the
                    # next disturbance let it go. Either way the joints broke away into the
                    # grasped door (knob up to 390 N); stuck at the output torque, they do not.
                    self._torque_ref = self.torque
                    self._torque_integral = 0.0
                elif loop:
                    self._torque_integral = self.motor_torque - self._torque_ref
                else:
                    self._torque_ref = self.motor_torque
                    self._torque_integral = 0.0
                self.torque_loop = loop

    def _note_age(self, reference: int) -> None:
        """Sensor-to-actuation age of an applied COMMAND: now - sampling of the STATE it names."""
        sampled = self._state_sampled[reference % codec.STATE_SEQUENCE_MODULO]
        if sampled is None or sampled > self._now:
            return  # a number this module never sent (the host's first COMMANDs)
        age = self._now - sampled
        self.ages.append(age)
        key = int(age / AGE_BIN)
        self.age_counts[key] = self.age_counts.get(key, 0) + 1
        self.age_samples += 1

    def latency_figures(self) -> dict[str, float]:
        """Sensor-to-actuation age over the last :data:`AGE_WINDOW` COMMANDs applied, ms.

        Keys ``sensor_to_actuation_p50_ms``, ``_p99_ms``, ``_max_ms`` (NaN before any COMMAND
        that named a STATE) and ``sensor_to_actuation_samples``.
        """
        ages = self.age_array()
        p50, p99, top = window_figures(ages)
        return {
            "sensor_to_actuation_p50_ms": p50 * 1e3,
            "sensor_to_actuation_p99_ms": p99 * 1e3,
            "sensor_to_actuation_max_ms": top * 1e3,
            "sensor_to_actuation_samples": float(ages.size),
        }

    def age_array(self) -> np.ndarray:
        """The last :data:`AGE_WINDOW` ages, s (a copy)."""
        return np.fromiter(self.ages, dtype=float, count=len(self.ages))

    def age_histogram(self) -> dict[int, int]:
        """All ages since start: bin index (age // :data:`AGE_BIN`) -> count (a copy)."""
        return dict(self.age_counts)

    def _respond(
        self,
        request: int,
        token: int,
        result: Result,
        parameter: Parameter = Parameter.NONE,
        value: float | None = None,
    ) -> None:
        signals: dict[str, float] = {
            "request": request,
            "token": token,
            "result": int(result),
            "parameter": int(parameter),
        }
        if parameter is not Parameter.NONE and value is not None:
            lo, hi = codec.signal_range(Frame.RESPONSE, parameter.signal)
            signals[parameter.signal] = min(max(value, lo), hi)
        self._queue(*codec.encode(Frame.RESPONSE, self.node_id, **signals))

    def _on_request(self, signals: dict) -> None:
        request, token, argument = (
            int(signals["request"]),
            int(signals["token"]),
            int(signals["argument"]),
        )
        if request == Request.HOME:
            if argument != codec.HOME_KEY:
                self.counters.rx_refused_unsafe += 1
                self._respond(request, token, Result.REFUSED)
                return
            if self.mode not in HOMING_ALLOWED_FROM:
                self._respond(request, token, Result.REFUSED)
                return
            self._enter(Mode.HOMING)
            self._respond(request, token, Result.OK)
        elif request == Request.SET_BRAKE:
            engage = bool(argument)
            if self.mode is Mode.OFF or (self.mode is Mode.FAULT and engage):
                if engage:
                    self._engage_brake()
                else:
                    self.flags &= ~FLAG_BRAKE_ENGAGED
                self._respond(request, token, Result.OK)
            else:
                self._respond(request, token, Result.REFUSED)
        elif request == Request.CLEAR_FAULT:
            if self.mode is Mode.FAULT:
                code = self.fault_code
                self.fault_code = FaultCode.NONE
                self.fault_detail = 0
                self.flags &= ~(FLAG_WATCHDOG_TRIPPED | FLAG_HOLDING)
                self.mode = Mode.OFF
                self.flags |= FLAG_BRAKE_ENGAGED
                self.motor_torque = 0.0
                if code is not FaultCode.NONE:
                    self._emit_emcy()
            self._respond(request, token, Result.OK)
        else:
            self._respond(request, token, Result.UNKNOWN_REQUEST)
        self._emit_status_if_changed()

    _CONFIG_FIELDS: ClassVar[dict[Parameter, tuple[str, float, float]]] = {
        Parameter.RATED_TORQUE: ("rated_torque", 0.0, 400.0),
        Parameter.POSITION_MIN: ("position_min", -2000.0, 2000.0),
        Parameter.POSITION_MAX: ("position_max", -2000.0, 2000.0),
        Parameter.WATCHDOG_TIMEOUT: ("watchdog_timeout", 0.002, 10.0),
        Parameter.HOLD_TIME: ("hold_time", 0.0, 60.0),
        Parameter.VELOCITY_LIMIT: ("velocity_limit", 0.0, 30.0),
        Parameter.ACCELERATION_LIMIT: ("acceleration_limit", 0.0, 1000.0),
        Parameter.STATE_PERIOD: ("state_period", 0.0, 1.0),
        Parameter.HEARTBEAT_PERIOD: ("heartbeat_period", 0.01, 10.0),
        Parameter.STATUS_INTERVAL: ("status_interval", 1.0, 255.0),
    }

    def _on_config(self, signals: dict) -> None:
        operation, token = int(signals["operation"]), int(signals["token"])
        try:
            parameter = Parameter(int(signals["parameter"]))
            name, lo, hi = self._CONFIG_FIELDS[parameter]
        except (ValueError, KeyError):
            self._respond(operation, token, Result.UNKNOWN_PARAMETER)
            return
        if operation == Request.CONFIG_WRITE:
            value = float(signals[parameter.signal])
            if not lo <= value <= hi or (parameter is Parameter.RATED_TORQUE and value <= 0.0):
                self._respond(
                    operation, token, Result.OUT_OF_RANGE, parameter, getattr(self.config, name)
                )
                return
            if parameter is Parameter.STATUS_INTERVAL:
                value = round(value)
            setattr(self.config, name, value)
        elif operation != Request.CONFIG_READ:
            self._respond(operation, token, Result.UNKNOWN_REQUEST)
            return
        self._respond(operation, token, Result.OK, parameter, getattr(self.config, name))

    # ------------------------------------------------------------------ transmission
    def _status_signals(self) -> dict:
        return {
            "mode": int(self.mode),
            "fault_code": min(int(self.fault_code), 15),
            "status": int(self.flags),
        }

    def _queue(self, arbitration_id: int, data: bytes) -> None:
        if self.injection.silent:
            return
        if (
            self.injection.drop_probability > 0.0
            and self.rng.random() < self.injection.drop_probability
        ):
            self.counters.tx_dropped += 1
            return
        p = self.injection.corrupt_probability
        if p > 0.0 and self.rng.random() < p:
            self.counters.tx_corrupted += 1
            if self.rng.random() < 0.5:
                data = bytes(self.rng.integers(0, 256, size=int(self.rng.integers(0, 9))).tolist())
            else:
                data = bytes(self.rng.integers(0, 256, size=len(data)).tolist())
        self.counters.tx_frames += 1
        self._outbox.append((arbitration_id, data))

    def _emit_state_pair(self) -> None:
        """A STATE; the STATUS after it every ``status_interval``-th STATE or on a change."""
        self._state_sequence = (self._state_sequence + 1) % codec.STATE_SEQUENCE_MODULO
        self._state_sampled[self._state_sequence] = self._sample_time
        lo_p, hi_p = codec.signal_range(Frame.STATE, "position")
        lo_v, hi_v = codec.signal_range(Frame.STATE, "velocity")
        lo_t, hi_t = codec.signal_range(Frame.STATE, "torque")
        self._queue(
            *codec.encode(
                Frame.STATE,
                self.node_id,
                position=min(max(self.position, lo_p), hi_p),
                velocity=min(max(self.velocity, lo_v), hi_v),
                torque=min(max(self.torque, lo_t), hi_t),
            )
        )
        self._states_since_status += 1
        if self._states_since_status >= max(1, int(self.config.status_interval)):
            self._emit_status()
        else:
            self._emit_status_if_changed()
        self._last_state_tx = self._now

    def _emit_status(self) -> None:
        """A STATUS; its state_sequence is the newest STATE's number (repeated on a change)."""
        lo, hi = codec.signal_range(Frame.STATUS, "motor_current")
        self._states_since_status = 0
        self._queue(
            *codec.encode(
                Frame.STATUS,
                self.node_id,
                motor_current=min(max(self.current, lo), hi),
                motor_torque=self.motor_torque,
                command_sequence=self._command_sequence,
                state_sequence=self._state_sequence,
                **self._status_signals(),
            )
        )
        self._last_reported_status = (int(self.mode), int(self.fault_code), int(self.flags))

    def _emit_status_if_changed(self) -> None:
        if self._last_reported_status != (int(self.mode), int(self.fault_code), int(self.flags)):
            self._emit_status()

    def _emit_emcy(self) -> None:
        lo, hi = codec.signal_range(Frame.EMCY, "detail")
        self._queue(
            *codec.encode(
                Frame.EMCY,
                self.node_id,
                fault_code=int(self.fault_code),
                mode=int(self.mode),
                status=int(self.flags),
                detail=int(min(max(self.fault_detail, lo), hi)),
            )
        )

    def _reply_state(self) -> None:
        if self.config.state_period == 0.0:
            self._emit_state_pair()

    def _periodic_tx(self, now: float) -> None:
        cfg = self.config
        if cfg.state_period > 0.0 and now - self._last_state_tx >= cfg.state_period:
            self._emit_state_pair()
        else:
            self._emit_status_if_changed()
        if now - self._last_heartbeat_tx >= cfg.heartbeat_period:
            self._last_heartbeat_tx = now
            self._heartbeat_counter = (self._heartbeat_counter + 1) & 0xFF
            self._queue(
                *codec.encode(
                    Frame.MODULE_HEARTBEAT,
                    self.node_id,
                    counter=self._heartbeat_counter,
                    **self._status_signals(),
                )
            )

    def drain(self) -> list[tuple[int, bytes]]:
        """Frames queued since the last call, as (arbitration id, data), in send order."""
        out, self._outbox = self._outbox, []
        return out
