"""Pure core of one joint driver: host mode machine, watchdog, clamping, counters, bus load.

No rclpy and no python-can in here: the node (``joint_driver_node``) feeds received frames to
:meth:`DriverCore.on_frame`, calls :meth:`DriverCore.cycle` at the control rate, sends the frames it
returns and publishes :meth:`DriverCore.state`. Everything is a function of the times passed in,
so tests drive it with a fake clock.

Host modes (``ModuleState.MODE_*``) map onto firmware modes: PASSIVE runs on the module's TORQUE
mode with the torque computed by :class:`~mrr_joint_driver.passive.PassiveCompensator` (thesis 2.2).
Switching is bumpless and allowed at any position (thesis 2.2-2.3): entering POSITION holds the
measured position with the sensed output torque as its starting feed-forward, entering TORQUE
starts the setpoint at the sensed output torque, entering PASSIVE blends from it, and the module
never passes through "torque off" (POSITION <-> TORQUE is one COMMAND).

Safe by construction (PROTOCOL.md, "Fault policy"): in FAULT the driver keeps commanding the
module every cycle, POSITION at the position held when the fault came (for ``module_hold_time``),
then OFF (motor off, brake on); heartbeats never stand in for commands. Frames with impossible
values are counted and dropped; frames on the module's host-to-module ids that this driver did
not send, and module frames that contradict the commands, are a bus conflict: FAULT
BUS_CONFLICT, the safe state, and ``STATUS_BUS_CONFLICT`` in ~/state.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

from mrr_model.friction import FrictionParams
from mrr_model.quantiles import nearest_rank
from mrr_protocol.bus_timing import frame_bits_many
from mrr_protocol.codec import WIRE_MODES, FaultCode, Frame, Mode, Parameter, Request, Result
from mrr_protocol.command_stamp import UNSTAMPED, stale_after_switch
from mrr_protocol.exceptions import MalformedFrame, ProtocolError, UnknownFrameId

from mrr_joint_driver.exceptions import ConfigError
from mrr_joint_driver.passive import STRATEGIES, PassiveCompensator
from mrr_joint_driver.strategies import DRIVER_STRATEGIES, LOOP_STRATEGY
from mrr_protocol import codec

# PASSIVE on the module's own torque loop (LOOP_STRATEGY): the output torque sensor, not a
# friction model, takes up the drive friction; the host sends gravity feed-forward minus a
# small virtual damping (the compensator's ``virtual_damping``), so a released joint stops.
# DRIVER_STRATEGIES: the host compensator's and the module loop's (mrr_joint_driver.strategies).


#: Modes ~/set_mode may request, and from which host modes (FAULT: clear it first; HOMING: wait).
SETTABLE_MODES = (Mode.OFF, Mode.POSITION, Mode.TORQUE, Mode.PASSIVE)
MODE_TRANSITIONS: dict[Mode, frozenset[Mode]] = {
    Mode.OFF: frozenset(SETTABLE_MODES),
    Mode.POSITION: frozenset(SETTABLE_MODES),
    Mode.TORQUE: frozenset(SETTABLE_MODES),
    Mode.PASSIVE: frozenset(SETTABLE_MODES),
    Mode.HOMING: frozenset(),
    Mode.FAULT: frozenset(),
}

#: Why a transition out of a mode is refused.
REFUSAL_REASON = {
    Mode.HOMING: "homing is in progress; wait until it completes",
    Mode.FAULT: "the module is in FAULT; call ~/clear_fault first",
}

#: Largest state_sequence gap counted as dropped frames; a larger jump (or a repeat) is a frame
#: from another sender: dropped, and a bus conflict.
MAX_COUNTED_GAP = 32
#: Consecutive STATUS frames whose sequence follows each other, but not the one accepted last,
#: after which the driver takes them as the module's own (a module restarted on a live bus).
SEQUENCE_RESYNC_RUN = 3
#: A module silent for this long (s) may come back with any position and sequence (restart).
RESYNC_SILENCE = 0.1
#: Commands the module's STATUS.command_sequence is compared with (the latest ones sent).
RECENT_COMMANDS = 4
#: Host-to-module frames remembered as sent, to tell their echoes from another sender's frames.
SENT_MEMORY = 512

# Status bits of ~/state (ModuleState.STATUS_*), from the codec's one table.
STATUS_SETPOINT_CLAMPED = codec.STATUS_BITS["setpoint_clamped"]
STATUS_MODULE_LOST = codec.STATUS_BITS["module_lost"]
STATUS_BUS_CONFLICT = codec.STATUS_BITS["bus_conflict"]
#: ``STATUS_BUS_CONFLICT`` stays set this long (s) after the last conflicting frame.
CONFLICT_SHOW_TIME = 1.0

#: Host-detected faults: no state from the module (bus healthy, or bus down).
HOST_LOSS_FAULTS = frozenset({FaultCode.MODULE_LOST, FaultCode.BUS_ERROR})
#: Fault codes a module may report (the others are host-side only, or undefined).
MODULE_FAULT_CODES = frozenset(
    int(code)
    for code in FaultCode
    if code
    not in (
        FaultCode.MODULE_LOST,
        FaultCode.BUS_ERROR,
        FaultCode.BUS_CONFLICT,
        FaultCode.COMMAND_EXPIRED,
    )
)
#: Modes a module may report (PASSIVE is host-side only).
MODULE_WIRE_MODES = frozenset(int(mode) for mode in WIRE_MODES)
#: Output-torque samples averaged for a bumpless entry (8 cycles, 32 ms at 250 Hz).
TORQUE_AVERAGE = 8
#: Above this speed (rad/s) a joint counts as moving for a bumpless TORQUE entry.
MOVING_VELOCITY = 0.01
#: Host timeout margin over two control periods, s: the host detects a silent module within
#: three cycles plus this (PROTOCOL.md, "Timeouts").
MODULE_TIMEOUT_MARGIN = 0.035

FAULT_TEXT = {
    FaultCode.NONE: "",
    FaultCode.HOST_WATCHDOG: "module watchdog: no command from the host in time",
    FaultCode.HARD_LIMIT: "hard limit exceeded",
    FaultCode.OVER_TORQUE: "output torque above the module's limit",
    FaultCode.ENCODER: "encoder fault",
    FaultCode.TORQUE_SENSOR: "torque sensor fault",
    FaultCode.OVER_TEMPERATURE: "over temperature",
    FaultCode.MODULE_LOST: "module lost",
    FaultCode.BUS_ERROR: "CAN bus error",
    FaultCode.INJECTED: "fault injected (test)",
    FaultCode.BUS_CONFLICT: "bus conflict: another sender on the module's ids",
    FaultCode.COMMAND_EXPIRED: "command expired: the commanding layer fell silent in TORQUE",
}


@dataclass
class DriverConfig:
    """Parameters of one driver (units SI; see config/*.yaml).

    Attributes:
        module: module name (node name), e.g. "shoulder".
        node_id: CAN node id 1..127.
        rated_torque: module rating, N·m; no torque beyond it is ever sent.
        position_min: lower joint limit, rad.
        position_max: upper joint limit, rad.
        control_rate: cycle rate, Hz.
        module_timeout: host watchdog, s: MODULE_LOST when no state came for this long
            (0: two control periods + 35 ms, so the loss shows within three cycles + 35 ms)
            and ``module_timeout_cycles`` on-time cycles went unanswered.
        module_timeout_cycles: consecutive cycles without a state frame that raise
            MODULE_LOST; a cycle that ran late (the host stalled) is not counted.
        request_timeout: how long a home/brake/clear request waits for the module's answer, s.
        module_watchdog_timeout: module-side watchdog written to the module on connect, s.
        module_hold_time: how long the module holds position after its watchdog trips
            before braking, written on connect, s.
        command_timeout: in TORQUE, a command (``~/command``, or the arm controller's force
            law) is valid this long, s (0: two control periods + 35 ms, like
            ``module_timeout``). The default, 0.1 s, fits a commander that streams at the
            control rate over DDS on a loaded host (the standalone wrist node's commands came
            up to 48 ms apart on this 2-core host); a dead commander's torque acts at most
            that long. Once a command stream has started in a TORQUE entry, a silent
            or hung commander is COMMAND_EXPIRED: the safe state holds, then brakes. The
            entry's own torque (no command yet) never expires; a POSITION setpoint is a hold
            by itself and does not expire.
        passive_strategy: default PASSIVE strategy (one of :data:`DRIVER_STRATEGIES`;
            ``torque_loop`` needs ``torque_loop``).
        torque_friction_assist: in TORQUE, run the wanted torque (setpoint + feed-forward)
            through the PASSIVE compensator as its feed-forward, with the PASSIVE strategy: the
            module's TORQUE mode drives the motor current open loop, so without it the harmonic
            drive's friction eats up to a static friction level of every command.
        torque_loop: in TORQUE, ask the module to close its torque loop on the output torque
            sensor (COMMAND.torque_loop, PROTOCOL.md): the output torque, not the motor current,
            then follows the command, friction included. Excludes ``torque_friction_assist``
            (the friction would be compensated twice). PASSIVE uses it only with the
            ``torque_loop`` strategy.
        bitrate: nominal bus bit rate for the bus-load figure, bit/s.
        latency_window: command-to-state latency samples kept for percentiles.
        position_margin: a reported position beyond the limits by more than this is
            impossible (the hard stops sit a few degrees out), rad.
        velocity_limit: a reported speed above this is impossible, rad/s.
        torque_sensor_range: a reported output torque above this many ratings is impossible.
        status_interval: the lean cycle (PROTOCOL.md, "Lean cycle"): the module sends STATUS
            after every ``status_interval``-th STATE only (and at once on any flag, mode or
            fault change); written to the module on connect when not 1. 1..32.
    """

    module: str
    node_id: int
    rated_torque: float
    position_min: float
    position_max: float
    control_rate: float = 250.0
    module_timeout: float = 0.0
    module_timeout_cycles: int = 3
    request_timeout: float = 0.5
    module_watchdog_timeout: float = 0.050
    module_hold_time: float = 0.500
    command_timeout: float = 0.1
    passive_strategy: str = "model"
    torque_friction_assist: bool = False
    torque_loop: bool = False
    bitrate: float = 1_000_000.0
    latency_window: int = 5000
    position_margin: float = 0.25
    velocity_limit: float = 10.0
    torque_sensor_range: float = 2.0
    status_interval: int = 1

    def __post_init__(self) -> None:
        if not self.module or not self.module.replace("_", "").isalnum():
            raise ConfigError("module", self.module, "a non-empty name of letters, digits and _")
        if not 1 <= self.node_id <= codec.MAX_NODE_ID:
            raise ConfigError("node_id", self.node_id, "1..127")
        if not (math.isfinite(self.rated_torque) and 0.0 < self.rated_torque <= 327.0):
            raise ConfigError("rated_torque", self.rated_torque, "0 < N·m <= 327 (STATE range)")
        if not self.position_min < self.position_max:
            raise ConfigError(
                "position_min/position_max",
                (self.position_min, self.position_max),
                "position_min < position_max",
            )
        lowest, highest = codec.signal_range(Frame.COMMAND, "position_setpoint")
        if not lowest <= self.position_min < self.position_max <= highest:
            raise ConfigError(
                "position_min/position_max",
                (self.position_min, self.position_max),
                f"within the COMMAND's position range {lowest:g}..{highest:g} rad",
            )
        if not (isinstance(self.status_interval, int) and 1 <= self.status_interval <= 32):
            raise ConfigError("status_interval", self.status_interval, "an integer 1..32")
        if not 1.0 <= self.control_rate <= 2000.0:
            raise ConfigError("control_rate", self.control_rate, "1..2000 Hz")
        if self.module_timeout_cycles < 1:
            raise ConfigError("module_timeout_cycles", self.module_timeout_cycles, ">= 1")
        if self.module_timeout < 0.0:
            raise ConfigError("module_timeout", self.module_timeout, ">= 0 s")
        if not 0.002 <= self.module_watchdog_timeout <= 10.0:
            raise ConfigError(
                "module_watchdog_timeout", self.module_watchdog_timeout, "0.002..10 s"
            )
        if not 0.0 <= self.module_hold_time <= 60.0:
            raise ConfigError("module_hold_time", self.module_hold_time, "0..60 s")
        if not 0.0 <= self.command_timeout <= 10.0:
            raise ConfigError("command_timeout", self.command_timeout, "0..10 s")
        if self.passive_strategy not in DRIVER_STRATEGIES:
            raise ConfigError(
                "passive_strategy", self.passive_strategy, f"one of {DRIVER_STRATEGIES}"
            )
        if self.passive_strategy == LOOP_STRATEGY and not self.torque_loop:
            raise ConfigError(
                "passive_strategy", LOOP_STRATEGY, "a host strategy unless torque_loop is true"
            )
        if self.torque_loop and self.torque_friction_assist:
            raise ConfigError(
                "torque_friction_assist",
                True,
                "false when torque_loop is true (the module's torque loop already takes up "
                "the friction)",
            )

    @property
    def period(self) -> float:
        """Control period, s."""
        return 1.0 / self.control_rate

    @property
    def effective_module_timeout(self) -> float:
        """Host watchdog timeout actually used, s."""
        if self.module_timeout > 0.0:
            return self.module_timeout
        return 2.0 * self.period + MODULE_TIMEOUT_MARGIN

    @property
    def effective_command_timeout(self) -> float:
        """How long a TORQUE command is valid, s (``command_timeout``, 0: the default)."""
        if self.command_timeout > 0.0:
            return self.command_timeout
        return 2.0 * self.period + MODULE_TIMEOUT_MARGIN


@dataclass
class Counters:
    """Frame and input counters reported in /diagnostics."""

    cycles: int = 0
    late_cycles: int = 0
    tx_frames: int = 0
    rx_frames: int = 0
    state_frames: int = 0
    dropped_frames: int = 0
    sequence_resyncs: int = 0
    malformed_frames: int = 0
    unknown_id_frames: int = 0
    foreign_frames: int = 0
    own_echoes: int = 0
    error_frames: int = 0
    bus_errors: int = 0
    bus_reopens: int = 0
    nonfinite_setpoints: int = 0
    clamped_setpoints: int = 0
    refused_commands: int = 0
    expired_commands: int = 0
    #: ~/command messages stamped at or before the last accepted set_mode: dropped
    commands_stale_after_switch: int = 0
    #: ~/command messages with a zero stamp (taken as before: not ordered against switches)
    commands_unstamped: int = 0
    module_faults: int = 0
    module_lost: int = 0
    implausible_frames: int = 0
    foreign_commands: int = 0
    bus_conflicts: int = 0
    unanswered_late_cycles: int = 0


@dataclass
class StateSnapshot:
    """The content of one ModuleState message (without header)."""

    module: str
    mode: int
    firmware_mode: int
    position: float
    velocity: float
    torque: float
    motor_current: float
    setpoint: float
    torque_command: float
    status: int
    fault_code: int
    fault_message: str
    passive_strategy: str


@dataclass
class _Pending:
    request: Request
    token: int
    deadline: float
    result: tuple[bool, str] | None = None


@dataclass
class _ModuleView:
    """What the host knows of the module, from its frames."""

    position: float = 0.0
    velocity: float = 0.0
    torque: float = 0.0
    motor_current: float = 0.0
    motor_torque: float = 0.0
    firmware_mode: int = int(Mode.OFF)
    fault_code: int = 0
    status: int = 1  # brake engaged until told otherwise
    state_sequence: int | None = None
    #: number of the newest STATE accepted (STATUS.state_sequence numbering; None until the
    #: first STATUS): what COMMAND.state_reference carries
    state_number: int | None = None
    #: STATEs accepted since the last accepted STATUS, and since the last STATUS seen at all
    states_since_status: int = 0
    states_since_seen: int = 0
    #: (mode, fault code, flags) of the last accepted STATUS
    status_content: tuple[int, int, int] | None = None
    last_state: float | None = None
    last_status: float | None = None
    last_heartbeat: float | None = None
    fresh_state: bool = False
    #: the module's position-profile acceleration limit (CONFIG_READ on connect), rad/s²;
    #: None until read: a hold then takes no braking distance
    acceleration_limit: float | None = None
    #: the last output torques read, N·m: their mean is what a bumpless entry starts from (one
    #: sample carries the sensor's noise, which the module's torque loop would integrate)
    torques: deque[float] = field(default_factory=lambda: deque(maxlen=TORQUE_AVERAGE))

    @property
    def mean_torque(self) -> float:
        """Mean of the last output torques read, N·m (the last one before any)."""
        return sum(self.torques) / len(self.torques) if self.torques else self.torque


class BusMeter:
    """Bus time of the frames seen on one bus, for the bus-load figure.

    One per bus: a standalone driver owns one; the drivers hosted by one container process share
    one. :meth:`add` only queues the frame; the exact stuffed bit lengths are computed when the
    load is read (once a second, for /diagnostics), for all queued frames at once
    (:func:`~mrr_protocol.bus_timing.frame_bits_many`): counted one by one they were the
    largest cost of a driver's receive path. Thread-safe (the control thread adds, the
    executor thread reads).

    Args:
        bitrate: nominal bit rate, bit/s.
        max_pending: frames queued before they are counted without waiting for a read.
    """

    def __init__(self, bitrate: float, max_pending: int = 20_000) -> None:
        self.bitrate = bitrate
        self.max_pending = max_pending
        self._pending: list[tuple[float, int, bytes]] = []
        self._bits: deque[tuple[float, int]] = deque()
        self._sum = 0
        self._lock = threading.Lock()  # the queue of frames not yet counted
        self._read_lock = threading.Lock()  # the counted frames (readers only)

    def add(self, now: float, arbitration_id: int, data: bytes) -> None:
        """Count one base-format frame seen (or sent) at ``now``, s; invalid frames are ignored."""
        if not 0 <= arbitration_id <= 0x7FF or len(data) > 8:
            return
        with self._lock:
            self._pending.append((now, arbitration_id, data))
            if len(self._pending) >= self.max_pending:
                self._count_pending()

    def _count_pending(self) -> None:
        # under self._lock: only a full queue gets here (add), a rare case
        pending, self._pending = self._pending, []
        self._count(pending)

    def _count(self, pending: list[tuple[float, int, bytes]]) -> None:
        if not pending:
            return
        stamps, ids, payloads = zip(*pending, strict=True)
        bits = frame_bits_many(ids, payloads).tolist()
        self._bits.extend(zip(stamps, bits, strict=True))
        self._sum += sum(bits)

    def load(self, now: float, window: float = 1.0) -> float:
        """Fraction of bus time used by the frames of the last ``window`` s.

        The queued frames are counted outside the lock that :meth:`add` takes: a control
        thread adding a frame never waits for this count.
        """
        with self._lock:
            pending, self._pending = self._pending, []
        with self._read_lock:
            self._count(pending)
            while self._bits and self._bits[0][0] < now - window:
                self._sum -= self._bits.popleft()[1]
            return self._sum / (self.bitrate * window)


@dataclass
class Backoff:
    """Exponential back-off for reopening the bus: initial, ×factor per failure, capped."""

    initial: float = 0.1
    factor: float = 2.0
    maximum: float = 5.0
    _next: float = field(default=0.0, init=False)

    def __post_init__(self) -> None:
        self._next = self.initial

    def next_delay(self) -> float:
        """Delay before the next attempt, s; grows with each call."""
        delay = self._next
        self._next = min(self.maximum, self._next * self.factor)
        return delay

    def reset(self) -> None:
        """After a success: start again from the initial delay."""
        self._next = self.initial


class DriverCore:
    """Host side of one joint module.

    Args:
        config: driver configuration.
        nominal_friction: the driver's nominal friction model for PASSIVE.
        compensator_factory: builds the PASSIVE compensator (tests may replace it).
        bus_meter: bus-load accounting shared with the other drivers on the same bus (a
            container); by default the core has its own.
    """

    def __init__(
        self,
        config: DriverConfig,
        nominal_friction: FrictionParams,
        compensator_factory: Callable[..., PassiveCompensator] = PassiveCompensator,
        bus_meter: BusMeter | None = None,
    ) -> None:
        self.config = config
        self.counters = Counters()
        self.module = _ModuleView()
        self.mode = Mode.OFF
        self.setpoint = 0.0
        self.feedforward = 0.0
        self.torque_command = 0.0
        #: a POSITION entry the module has not confirmed yet: its hold target follows the joint
        self._position_entry = False
        #: the POSITION target is an entry's hold (no caller's target since the entry)
        self._entry_hold = False
        #: the node clock's time (s, the clock ~/command stamps use) when the last set_mode
        #: was accepted; a command stamped at or before it is dropped (None: not known)
        self.switched_at: float | None = None
        #: when the last command of this TORQUE entry came (the cycle before it), s; None
        #: before the first: the entry's own torque never expires (command_timeout)
        self._commanded_at: float | None = None
        #: the safe state's hold: the output torque carried when the fault came, as the
        #: POSITION feed-forward (a bumpless hold, as a POSITION entry)
        self.hold_feedforward = 0.0
        self._passive_loop = config.passive_strategy == LOOP_STRATEGY
        host_strategy = "model" if self._passive_loop else config.passive_strategy
        self.passive = compensator_factory(
            nominal_friction, strategy=host_strategy, max_torque=config.rated_torque
        )
        self.connected = False
        self.host_fault = FaultCode.NONE
        self.fault_message = "waiting for the first frame from the module"
        self.clamped = False
        self.bus_error: str | None = None
        self._started: float | None = None
        self._last_cycle: float | None = None
        self._sequence = 0
        self._heartbeat_counter = 0
        self._token = 0
        self._pending: dict[int, _Pending] = {}
        self._sent_at: list[float | None] = [None] * codec.COMMAND_SEQUENCE_MODULO
        self.latencies: deque[float] = deque(maxlen=config.latency_window)
        self.bus_meter = bus_meter or BusMeter(config.bitrate)
        self._cycle_times: deque[float] = deque(maxlen=max(2, int(config.control_rate)))
        self._mode_before_homing = Mode.OFF
        self._unanswered = 0
        self._config_plan: deque = deque()
        self._config_outstanding: tuple | None = None
        self._config_problems: list[str] = []
        self.config_status = "not connected"
        # the safe state (FAULT): where it holds, since when, and whether a module that comes
        # back from a loss re-latches the hold at the position it reports
        self.fault_since: float | None = None
        self.hold_position = 0.0
        self._relatch_hold = False
        self._brake_request_at = -math.inf
        # bus conflicts: the frames this driver sent (their echoes are no conflict), the wire
        # mode of each COMMAND sequence, and the STATUS sequence run being checked for a resync
        # each entry [frame, echo still due]; per frame the entries whose echo is due, oldest
        # first (a COMMAND's bytes repeat every 64 sequence numbers)
        self._sent_frames: deque[list] = deque()
        self._echo_due: dict[tuple[int, bytes], deque[list]] = {}
        self._sent_mode: list[int | None] = [None] * codec.COMMAND_SEQUENCE_MODULO
        self._recent_sequences: deque[int] = deque(maxlen=RECENT_COMMANDS)
        self._resync_sequence: int | None = None
        self._resync_run = 0
        self._state_candidate: tuple[float, float] | None = None
        self._state_run = 0
        self.last_conflict: float | None = None
        self.conflict_reason = ""
        self._homing_finished = False
        #: fault transitions not yet reported: (fault code, message); the node logs each once
        #: at ERROR and publishes /diagnostics at once (:meth:`take_fault_events`)
        self.fault_events: list[tuple[int, str]] = []

    # ------------------------------------------------------------------ receive path
    def _count_bits(self, now: float, arbitration_id: int, data: bytes) -> None:
        self.bus_meter.add(now, arbitration_id, data)

    def note_malformed(self, count: int) -> None:
        """``count`` datagrams arrived that were no CAN frame at all (counted as malformed)."""
        self.counters.malformed_frames += count

    def note_foreign_frames(self, count: int) -> None:
        """``count`` valid frames of other nodes were seen (a container counts them once).

        Their bus time is accounted by the container in the shared :class:`BusMeter`.
        """
        self.counters.foreign_frames += count

    def on_frame(
        self,
        arbitration_id: int,
        data: bytes,
        now: float,
        *,
        is_extended_id: bool = False,
        is_error_frame: bool = False,
    ) -> None:
        """Handle one received frame. Never raises: bad frames are counted and ignored."""
        if is_error_frame:
            self.counters.error_frames += 1
            return
        try:
            frame, node_id = codec.split_id(arbitration_id, is_extended_id)
        except UnknownFrameId:
            self.counters.unknown_id_frames += 1
            if not is_extended_id:
                self._count_bits(now, arbitration_id, data)
            return
        if node_id != self.config.node_id:
            self.counters.foreign_frames += 1
            self._count_bits(now, arbitration_id, data)
            return
        if frame in codec.HOST_TO_MODULE:
            self._on_host_frame(frame, arbitration_id, data, now)
            return
        self._count_bits(now, arbitration_id, data)
        try:
            decoded = codec.decode(arbitration_id, data)
        except (MalformedFrame, ProtocolError):
            self.counters.malformed_frames += 1
            return
        self.counters.rx_frames += 1
        problem = self._implausible(decoded, now)
        if problem is not None:
            self.counters.implausible_frames += 1
            if problem:  # a contradiction, not only an impossible value
                self._conflict(now, problem)
            return
        self._handle(decoded, now)

    # ------------------------------------------------------------------ bus conflicts
    def _record_sent(self, frame: tuple[int, bytes]) -> None:
        """Remember a host-to-module frame this driver sends, to recognise its echo."""
        entry = [frame, True]
        self._sent_frames.append(entry)
        self._echo_due.setdefault(frame, deque()).append(entry)
        if len(self._sent_frames) > SENT_MEMORY:
            old, due = self._sent_frames.popleft()
            if due:  # never echoed (SocketCAN does not loop a frame back to its sender)
                waiting = self._echo_due[old]
                waiting.popleft()  # the oldest entry of that frame: this one
                if not waiting:
                    del self._echo_due[old]

    def _on_host_frame(self, frame: Frame, arbitration_id: int, data: bytes, now: float) -> None:
        """A frame on one of the module's host-to-module ids: our echo, or another sender's."""
        key = (arbitration_id, bytes(data))
        waiting = self._echo_due.get(key)
        if waiting:
            # our own frame looped back by the bus (udp_multicast does); counted when sent
            self.counters.own_echoes += 1
            waiting.popleft()[1] = False
            if not waiting:
                del self._echo_due[key]
            return
        self._count_bits(now, arbitration_id, data)
        try:
            codec.decode(arbitration_id, data)
        except (MalformedFrame, ProtocolError):
            self.counters.malformed_frames += 1  # the module drops it too
            return
        self.counters.foreign_commands += 1
        self._conflict(
            now, f"a {frame.name} frame on id 0x{arbitration_id:03X} that this driver did not send"
        )
        if frame is Frame.CONFIG_REQUEST and self.connected:
            self._start_config_sync()  # the limits or the watchdog may have been overwritten

    def _conflict(self, now: float, reason: str) -> None:
        """A second sender on the module's ids: report it and put the module in the safe state."""
        self.counters.bus_conflicts += 1
        self.last_conflict = now
        self.conflict_reason = reason
        if self.mode is not Mode.FAULT:
            self._enter_fault(
                now,
                FaultCode.BUS_CONFLICT,
                f"bus conflict: {reason}; holding, then braking (classic CAN cannot tell "
                "senders apart: check for two hosts or nodes on one id, or garbage on the bus)",
            )

    def _implausible(self, decoded: codec.Decoded, now: float) -> str | None:
        """Why a module frame cannot be true.

        Returns:
            None if plausible; "" for an impossible value (dropped); a reason for a
            contradiction (dropped, and a bus conflict).
        """
        s = decoded.signals
        cfg = self.config
        view = self.module
        frame = decoded.frame
        if frame is Frame.STATE:
            position, velocity, torque = s["position"], s["velocity"], s["torque"]
            margin = cfg.position_margin
            if not cfg.position_min - margin <= position <= cfg.position_max + margin:
                return ""
            if abs(velocity) > cfg.velocity_limit:
                return ""
            if abs(torque) > cfg.torque_sensor_range * cfg.rated_torque:
                return ""
            last = view.last_state
            rebase = (
                self._homing_finished
                or view.firmware_mode == Mode.HOMING
                or last is None
                or now - last > RESYNC_SILENCE
            )
            if (
                not rebase
                and last is not None
                and not self._continuous(position, view.position, now - last)
            ):
                # a jump: another sender's, unless a steady run of states agrees with it (the
                # first state of a module can precede its first encoder reading)
                candidate = self._state_candidate
                follows = candidate is not None and self._continuous(
                    position, candidate[0], now - candidate[1]
                )
                self._state_run = self._state_run + 1 if follows else 1
                self._state_candidate = (position, now)
                if self._state_run < SEQUENCE_RESYNC_RUN:
                    return ""
            self._state_candidate = None
            self._state_run = 0
            return None
        if frame in (Frame.STATUS, Frame.EMCY, Frame.MODULE_HEARTBEAT):
            mode, fault_code = int(s["mode"]), int(s["fault_code"])
            if mode not in MODULE_WIRE_MODES or fault_code not in MODULE_FAULT_CODES:
                return ""
            if (mode == Mode.FAULT) != (fault_code != FaultCode.NONE):
                return ""
        if frame is Frame.STATUS:
            if abs(s["motor_torque"]) > 1.05 * cfg.rated_torque + 0.05:
                return ""
            return self._check_sequences(s, now)
        return None

    def _continuous(self, position: float, previous: float, elapsed: float) -> bool:
        """Whether a joint can have gone from ``previous`` to ``position`` in ``elapsed`` s."""
        cfg = self.config
        return abs(position - previous) <= cfg.velocity_limit * (elapsed + cfg.period) + 0.01

    def _check_sequences(self, s: dict, now: float) -> str | None:
        """STATUS sequence numbers: they follow the module's last ones and echo our commands."""
        view = self.module
        sequence = int(s["state_sequence"])
        last = view.state_sequence
        # STATUS.state_sequence is the newest STATE's number: it has advanced by the STATEs
        # received since the last STATUS (several in the lean cycle, none for a STATUS sent on
        # a change); what it advanced beyond them are STATEs lost on the way
        received = view.states_since_status
        seen = view.states_since_seen
        view.states_since_seen = 0
        interval = self.config.status_interval
        silence = RESYNC_SILENCE + interval * self.config.period
        silent = view.last_status is None or now - view.last_status > silence
        content = (int(s["mode"]), int(s["fault_code"]), int(s["status"]))
        if last is not None and not silent:
            gap = (sequence - last - received) & 0xFF
            # a STATUS with no new STATE and nothing changed is a repeat: not the module's
            repeat = gap == 0 and received == 0 and content == view.status_content
            if gap > MAX_COUNTED_GAP or repeat:
                # a run follows on with the STATEs between (a repeat never follows)
                follows = (
                    seen > 0
                    and self._resync_sequence is not None
                    and sequence == ((self._resync_sequence + seen) & 0xFF)
                )
                self._resync_run = self._resync_run + 1 if follows else 1
                self._resync_sequence = sequence
                if self._resync_run < SEQUENCE_RESYNC_RUN:
                    return f"STATUS sequence {sequence} does not follow {last}"
                self.counters.sequence_resyncs += 1  # a steady run: the module's own
            else:
                self.counters.dropped_frames += gap
        self._resync_run = 0
        self._resync_sequence = None
        mode = int(s["mode"])
        command = int(s["command_sequence"])
        sent_mode = self._sent_mode[command]
        if (
            mode in (Mode.OFF, Mode.POSITION, Mode.TORQUE)
            and self.mode not in (Mode.FAULT, Mode.HOMING)
            and command in self._recent_sequences
            and sent_mode is not None
            and sent_mode != mode
        ):
            return (
                f"the module reports {_wire_name(mode)} after COMMAND {command}, "
                f"which was {_wire_name(sent_mode)}"
            )
        if mode == Mode.HOMING and self.mode not in (Mode.HOMING, Mode.FAULT):
            return "the module is homing, which this driver did not request"
        return None

    def _handle(self, decoded: codec.Decoded, now: float) -> None:
        s = decoded.signals
        view = self.module
        if decoded.frame is Frame.STATE:
            view.position, view.velocity, view.torque = s["position"], s["velocity"], s["torque"]
            view.torques.append(view.torque)
            view.last_state = now
            view.fresh_state = True
            view.states_since_status += 1
            view.states_since_seen += 1
            if view.state_number is not None:
                # numbered by the module +1 per STATE; its next STATUS confirms the number
                view.state_number = (view.state_number + 1) % codec.STATE_SEQUENCE_MODULO
            self.counters.state_frames += 1
            if self._relatch_hold:
                # back after a loss: hold where the module is now, not where it was
                self._relatch_hold = False
                self.hold_position = view.position
            if self._homing_finished:
                # the first state after homing, in the homed coordinates: hold there
                self._homing_finished = False
                self.mode = Mode.POSITION
                self.setpoint = view.position
                self.feedforward = 0.0
            if not self.connected:
                self.connected = True
                self._start_config_sync()
                if self.host_fault is FaultCode.NONE and self.mode is not Mode.FAULT:
                    self.fault_message = ""
        elif decoded.frame is Frame.STATUS:
            view.motor_current = s["motor_current"]
            view.motor_torque = s["motor_torque"]
            view.status = s["status"]
            view.state_sequence = s["state_sequence"]
            view.state_number = int(s["state_sequence"])
            view.states_since_status = 0
            view.status_content = (int(s["mode"]), int(s["fault_code"]), int(s["status"]))
            view.last_status = now
            sent = self._sent_at[s["command_sequence"]]
            if sent is not None:
                self.latencies.append(now - sent)
                self._sent_at[s["command_sequence"]] = None
            self._on_firmware(int(s["mode"]), int(s["fault_code"]), now)
        elif decoded.frame is Frame.EMCY:
            view.status = s["status"]
            self._on_firmware(
                int(s["mode"]), int(s["fault_code"]), now, emcy_detail=int(s["detail"])
            )
        elif decoded.frame is Frame.MODULE_HEARTBEAT:
            view.last_heartbeat = now
            view.status = s["status"]
            self._on_firmware(int(s["mode"]), int(s["fault_code"]), now)
        elif decoded.frame is Frame.RESPONSE:
            self._on_response(s)

    def _on_firmware(
        self, mode: int, fault_code: int, now: float, emcy_detail: int | None = None
    ) -> None:
        view = self.module
        previous_fault = view.fault_code
        view.firmware_mode = mode
        view.fault_code = fault_code
        if mode == Mode.FAULT:
            text = FAULT_TEXT[FaultCode(fault_code)]
            if emcy_detail is not None and fault_code == FaultCode.HOST_WATCHDOG:
                text += f" (silent for {emcy_detail} ms)"
            message = f"module fault {fault_code}: {text}"
            if self.mode is not Mode.FAULT:
                self.counters.module_faults += 1
                self._enter_fault(now, FaultCode(fault_code), message, host_side=False)
            elif self.host_fault is FaultCode.NONE and (
                previous_fault != fault_code or not self.fault_message
            ):
                self._set_fault_message(fault_code, message)
            elif self.host_fault is not FaultCode.NONE and previous_fault != fault_code:
                # e.g. the module's own watchdog tripped while the host had lost it
                self.fault_events.append((fault_code, f"{self.fault_message}; then {message}"))
        elif self.mode is Mode.HOMING and mode == Mode.POSITION:
            # homing done: hold where the module stopped, once its position in the homed
            # coordinates has arrived (the next STATE); until then heartbeats, as in HOMING
            self._homing_finished = True
        elif self.mode is Mode.HOMING and mode == Mode.OFF:
            self.mode = Mode.OFF

    # ------------------------------------------------------------------ faults
    def _set_fault_message(self, code: int, message: str) -> None:
        self.fault_message = message
        self.fault_events.append((int(code), message))

    def _enter_fault(
        self, now: float, code: FaultCode, message: str, *, host_side: bool = True
    ) -> None:
        """Enter FAULT: the safe state starts holding where the module is (PROTOCOL.md)."""
        self._homing_finished = False
        if host_side:
            self.host_fault = code
        self.fault_since = now
        # a module in FAULT refuses commands: the sequence it echoes goes stale
        self._recent_sequences.clear()
        holding = (
            self.mode is Mode.POSITION
            and self._entry_hold
            and not self._position_entry
            and self.module.firmware_mode == Mode.POSITION
        )
        if holding:
            # already holding (a task that stopped, say): keep the target the module is braking
            # the joint toward and the feed-forward it carries. A new hold latched while the
            # joint still decelerates lies further on, and in a closed chain (a grasped door)
            # joints latched at different instants strain the chain.
            self.hold_position = self.setpoint
            self.hold_feedforward = self.feedforward
        else:
            self.hold_position = self._stopping_point(now)
            self.hold_feedforward = self._clamp_torque(self.module.mean_torque)
        self.mode = Mode.FAULT
        self.setpoint = self.hold_position
        self.clamped = False
        self._commanded_at = None
        self._set_fault_message(code, message)

    def take_fault_events(self) -> list[tuple[int, str]]:
        """Fault transitions since the last call, (code, message), oldest first."""
        events, self.fault_events = self.fault_events, []
        return events

    @property
    def bus_conflict(self) -> bool:
        """Whether a bus conflict is being reported (``STATUS_BUS_CONFLICT``)."""
        if self.host_fault is FaultCode.BUS_CONFLICT:
            return True
        last = self.last_conflict
        return (
            last is not None
            and self._last_cycle is not None
            and (self._last_cycle - last <= CONFLICT_SHOW_TIME)
        )

    # ------------------------------------------------------------------ module configuration
    def _start_config_sync(self) -> None:
        """Write limits and watchdog to the module, read back its rating (on every (re)connect)."""
        cfg = self.config
        self._config_plan = deque(
            [
                (Request.CONFIG_WRITE, Parameter.POSITION_MIN, cfg.position_min),
                (Request.CONFIG_WRITE, Parameter.POSITION_MAX, cfg.position_max),
                (Request.CONFIG_WRITE, Parameter.WATCHDOG_TIMEOUT, cfg.module_watchdog_timeout),
                (Request.CONFIG_WRITE, Parameter.HOLD_TIME, cfg.module_hold_time),
                (Request.CONFIG_READ, Parameter.RATED_TORQUE, 0.0),
                (Request.CONFIG_READ, Parameter.ACCELERATION_LIMIT, 0.0),
            ]
        )
        if cfg.status_interval != 1:
            # the lean cycle; 1 (the module's default) is not written, so a module that
            # does not know the parameter still configures cleanly in the classic cycle
            self._config_plan.append(
                (Request.CONFIG_WRITE, Parameter.STATUS_INTERVAL, float(cfg.status_interval))
            )
        self._config_outstanding = None
        self._config_problems = []
        self.config_status = "in progress"

    def _config_frame(self, now: float) -> tuple[int, bytes] | None:
        outstanding = self._config_outstanding
        if outstanding is not None:
            token, item, deadline, tries = outstanding
            if now <= deadline:
                return None
            if tries >= 3:
                self._config_problems.append(f"no answer to {item[1].name}")
                self._config_outstanding = None
                return self._config_frame(now)
            self._config_outstanding = (token, item, now + self.config.request_timeout, tries + 1)
        else:
            if not self._config_plan:
                return None
            item = self._config_plan.popleft()
            self._token = (self._token + 1) & 0xFF
            token = self._token
            self._config_outstanding = (token, item, now + self.config.request_timeout, 1)
        operation, parameter, value = item
        return codec.encode(
            Frame.CONFIG_REQUEST,
            self.config.node_id,
            operation=int(operation),
            token=token,
            parameter=int(parameter),
            **{parameter.signal: value},
        )

    def _on_config_response(self, s: dict) -> bool:
        outstanding = self._config_outstanding
        if outstanding is None or int(s["token"]) != outstanding[0]:
            return False
        _, (_operation, parameter, _value), _, _ = outstanding
        self._config_outstanding = None
        result = int(s["result"])
        if result != Result.OK:
            try:
                name = Result(result).name
            except ValueError:
                name = str(result)
            self._config_problems.append(f"module refused {parameter.name}: {name}")
        elif parameter is Parameter.ACCELERATION_LIMIT:
            limit = float(s.get(parameter.signal, 0.0))
            self.module.acceleration_limit = limit if limit > 0.0 else None
        elif parameter is Parameter.RATED_TORQUE:
            rating = float(s.get(parameter.signal, 0.0))
            if rating + 0.01 < self.config.rated_torque:
                self._config_problems.append(
                    f"module rating {rating:g} N·m is below the driver's "
                    f"rated_torque {self.config.rated_torque:g} N·m"
                )
        if not self._config_plan and self._config_outstanding is None:
            self.config_status = "; ".join(self._config_problems) or "ok"
        return True

    def _on_response(self, s: dict) -> None:
        if int(s["request"]) in (Request.CONFIG_READ, Request.CONFIG_WRITE):
            self._on_config_response(s)
            return
        pending = self._pending.get(int(s["token"]))
        if pending is None or pending.request != s["request"]:
            return
        result = int(s["result"])
        if result == Result.OK:
            if pending.request is Request.HOME:
                self._mode_before_homing = self.mode
                self.mode = Mode.HOMING
                # the module's mode no longer follows the commands sent before
                self._recent_sequences.clear()
                pending.result = (True, "homing started")
            elif pending.request is Request.CLEAR_FAULT:
                # the module may have restarted meanwhile, or another sender overwritten its
                # limits or watchdog: write them again
                self._start_config_sync()
                self.mode = Mode.OFF
                self.host_fault = FaultCode.NONE
                self.fault_message = ""
                self.fault_since = None
                self._relatch_hold = False
                self._recent_sequences.clear()
                self.setpoint = self.module.position
                pending.result = (True, "fault cleared; module is OFF with the brake engaged")
            else:
                pending.result = (True, "brake command accepted")
        else:
            try:
                name = Result(result).name
            except ValueError:
                name = str(result)
            why = {
                Request.HOME: "homing is allowed from OFF, POSITION or TORQUE only",
                Request.SET_BRAKE: "the brake follows the mode outside OFF; set OFF first",
                Request.CLEAR_FAULT: "the module refused",
            }[pending.request]
            pending.result = (False, f"module answered {name}: {why}")

    # ------------------------------------------------------------------ inputs from ROS
    def command(
        self,
        setpoint: float,
        feedforward: float,
        now: float | None = None,
        stamp: float | None = None,
    ) -> tuple[bool, str]:
        """A ~/command message that came at ``now`` (monotonic s; None: at the last cycle).

        ``stamp``: the message's header stamp, s on the node clock (the one :meth:`set_mode`'s
        ``stamp`` is on); None for a command with no message (a node of the same process, on
        the control loop, in order with the switches). A command stamped at or before the last
        accepted switch was meant for the mode before it (a torque read as a position, or the
        reverse): dropped and counted in ``commands_stale_after_switch``
        (:func:`~mrr_protocol.command_stamp.stale_after_switch`). A zero stamp (an unstamped
        command) is accepted as before and counted in ``commands_unstamped``: nothing tells
        when it was sent.

        Returns (accepted, reason). Never raises.
        """
        if stamp == UNSTAMPED:
            self.counters.commands_unstamped += 1
        if not (math.isfinite(setpoint) and math.isfinite(feedforward)):
            self.counters.nonfinite_setpoints += 1
            return False, f"non-finite setpoint {setpoint} / feedforward {feedforward} dropped"
        if self.mode in (Mode.OFF, Mode.HOMING, Mode.FAULT) or not self.connected:
            self.counters.refused_commands += 1
            return False, f"commands are refused in {self.mode.name}"
        switched_at = self.switched_at
        if stale_after_switch(stamp, switched_at):
            self.counters.commands_stale_after_switch += 1
            return False, (
                f"command stamped {stamp:.3f} s, not after the switch to {self.mode.name} at "
                f"{switched_at:.3f} s: meant for the mode before it, dropped"
            )
        cfg = self.config
        clamped = False
        rating = cfg.rated_torque
        if abs(feedforward) > rating:
            feedforward = math.copysign(rating, feedforward)
            clamped = True
        if self.mode is Mode.POSITION:
            limited = min(max(setpoint, cfg.position_min), cfg.position_max)
        elif self.mode is Mode.TORQUE:
            limited = min(max(setpoint + feedforward, -rating), rating) - feedforward
        else:  # PASSIVE: the setpoint is ignored, only the feed-forward is used
            limited = setpoint
        clamped = clamped or limited != setpoint
        self.setpoint = limited
        self._position_entry = False  # the caller's target replaces the entry's hold
        self._entry_hold = False
        self.feedforward = feedforward
        if now is None:
            now = self._last_cycle if self._last_cycle is not None else -math.inf
        self._commanded_at = now
        self.clamped = clamped
        if clamped:
            self.counters.clamped_setpoints += 1
            return True, "clamped to the limits / rating"
        return True, ""

    def set_mode(
        self, mode: int, strategy: str = "", trend: int = 0, stamp: float | None = None
    ) -> tuple[bool, str]:
        """~/set_mode. Returns (success, message); bumpless and allowed at any position.

        ``stamp``: the node clock's time now, s (the clock ~/command stamps use); once the
        switch is accepted, :meth:`command` drops commands stamped at or before it (None: no
        command is checked until a switch with a time).
        """
        try:
            wanted = Mode(mode)
        except ValueError:
            wanted = None
        if wanted not in SETTABLE_MODES:
            names = ", ".join(f"{m.value} {m.name}" for m in SETTABLE_MODES)
            return False, f"unknown mode {mode}; valid modes: {names}"
        if not self.connected:
            return False, f"no frames from module node {self.config.node_id} yet"
        if wanted not in MODE_TRANSITIONS[self.mode]:
            return False, (
                f"cannot switch from {self.mode.name} to {wanted.name}: "
                f"{REFUSAL_REASON.get(self.mode, 'not allowed')}"
            )
        # Check everything before changing anything: a refused request changes nothing.
        if strategy == LOOP_STRATEGY and not self.config.torque_loop:
            return False, (
                f"passive strategy '{LOOP_STRATEGY}' needs the module's torque loop "
                "(driver parameter torque_loop); available: " + ", ".join(STRATEGIES)
            )
        if strategy and strategy not in DRIVER_STRATEGIES:
            return False, (
                f"unknown passive strategy '{strategy}'; available: "
                + ", ".join(DRIVER_STRATEGIES if self.config.torque_loop else STRATEGIES)
            )
        if trend not in (-1, 0, 1):
            return False, f"motion trend must be -1, 0 or +1, got {trend}"
        if strategy == LOOP_STRATEGY:
            self._passive_loop = True
        elif strategy:
            self.passive.set_strategy(strategy)
            self._passive_loop = False
        if trend:
            self.passive.set_trend(int(trend))
        view = self.module
        if wanted is Mode.POSITION and self.mode is not Mode.POSITION:
            # hold the measured position, with the torque the output now carries as the
            # feed-forward: the module's loop starts from the motor torque either way
            # (PROTOCOL.md, COMMAND), and the feed-forward keeps what the joint carries
            self.setpoint = view.position
            self.feedforward = self._clamp_torque(view.mean_torque)
            self._position_entry = True
            self._entry_hold = True
        elif wanted is Mode.POSITION:
            self.setpoint = view.position
        elif wanted is Mode.TORQUE and self.mode is not Mode.TORQUE:
            self.setpoint = self._torque_entry() - self.feedforward
            if self.config.torque_friction_assist:
                self.passive.reset(view.position, view.velocity, view.torque, view.torque)
        elif wanted is Mode.PASSIVE and self.mode is not Mode.PASSIVE:
            self.passive.reset(view.position, view.velocity, view.torque, view.motor_torque)
        previous = self.mode
        self.mode = wanted
        self.clamped = False
        self._commanded_at = None  # a new entry: its own torque until a command comes
        self.switched_at = stamp
        extra = f" (strategy {self.passive_strategy})" if wanted is Mode.PASSIVE else ""
        return True, f"{previous.name} -> {wanted.name}{extra}"

    @property
    def passive_strategy(self) -> str:
        """The PASSIVE strategy in effect (one of :data:`DRIVER_STRATEGIES`)."""
        return LOOP_STRATEGY if self._passive_loop else self.passive.strategy

    def _new_request(self, request: Request, now: float) -> int:
        self._token = (self._token + 1) & 0xFF
        self._pending[self._token] = _Pending(
            request, self._token, now + self.config.request_timeout
        )
        return self._token

    def start_request(
        self, request: Request, now: float, argument: int = 0
    ) -> tuple[int | None, list[tuple[int, bytes]], str]:
        """Begin home / set_brake / clear_fault.

        Returns:
            (token or None if refused locally, frames to send, message).
        """
        if request is Request.HOME and self.mode in (Mode.HOMING, Mode.FAULT):
            return None, [], f"cannot home in {self.mode.name}: {REFUSAL_REASON[self.mode]}"
        lost = self.host_fault in HOST_LOSS_FAULTS
        if request is Request.CLEAR_FAULT and lost and not self._module_alive(now):
            return None, [], "the module is still silent; cannot clear MODULE_LOST"
        if not self.connected:
            return None, [], f"no frames from module node {self.config.node_id} yet"
        if request is Request.HOME:
            argument = codec.HOME_KEY
        token = self._new_request(request, now)
        frame = codec.encode(
            Frame.REQUEST, self.config.node_id, request=int(request), token=token, argument=argument
        )
        self._count_bits(now, *frame)
        self._record_sent(frame)
        self.counters.tx_frames += 1
        return token, [frame], "sent"

    def poll_request(self, token: int, now: float) -> tuple[bool, str] | None:
        """Result of a request once answered or timed out, else None."""
        pending = self._pending.get(token)
        if pending is None:
            return False, "unknown request"
        if pending.result is None and now > pending.deadline:
            pending.result = (
                False,
                f"no answer from module node {self.config.node_id} within "
                f"{self.config.request_timeout:.3f} s",
            )
        if pending.result is not None:
            del self._pending[token]
        return pending.result

    # ------------------------------------------------------------------ cycle
    def _module_alive(self, now: float) -> bool:
        last = self.module.last_state
        return last is not None and now - last <= self.config.effective_module_timeout

    def note_bus_error(self, message: str) -> None:
        """A python-can error (send/recv failure, bus-off); the node reopens the bus."""
        self.counters.bus_errors += 1
        self.bus_error = message

    def note_bus_reopened(self) -> None:
        """The bus was reopened successfully."""
        self.counters.bus_reopens += 1
        self.bus_error = None

    def _torque_entry(self) -> float:
        """The torque TORQUE starts from: the output torque the joint carries now.

        Not the motor torque at rest: after a position move the stuck drive holds up to its
        breakaway torque in its friction (36 N·m on the shoulder), none of it on the output.
        Commanded as an output torque (the module's torque loop), it drove the joint into its
        hard limit; commanded open loop, it let the joint creep. While the joint
        moves, an open-loop command is a motor torque, part of it carrying the kinetic
        friction: there the motor torque is the one the output feels no step from.
        """
        view = self.module
        moving = abs(view.velocity) > MOVING_VELOCITY
        open_loop = not (self.config.torque_loop or self.config.torque_friction_assist)
        start = view.motor_torque if open_loop and moving else view.mean_torque
        return self._clamp_torque(start)

    def _clamp_torque(self, torque: float) -> float:
        rating = self.config.rated_torque
        return min(max(torque, -rating), rating)

    def _watchdog(self, now: float, on_time: bool) -> None:
        """Host watchdog: MODULE_LOST when the module answered none of our last frames.

        Counting unanswered cycles (not only wall time) keeps a stalled host process from
        blaming the module: a cycle that was not run sent nothing that could be answered, and
        a cycle that ran late (this process stalled) is not counted either.
        """
        if self._started is None:
            self._started = now
        view = self.module
        if view.fresh_state:
            self._unanswered = 0
        elif on_time:
            self._unanswered += 1
        else:
            self.counters.unanswered_late_cycles += 1
        if not self.connected or self.host_fault in HOST_LOSS_FAULTS:
            return
        cfg = self.config
        if self._unanswered >= cfg.module_timeout_cycles and not self._module_alive(now):
            age = now - view.last_state if view.last_state is not None else 0.0
            if self.mode is Mode.OFF and not self.bus_error:
                # Motor off and brake on: nothing to stop and nothing for an operator to
                # acknowledge. Report the loss and reconnect when frames return; a latched
                # FAULT here needed a clear_fault whenever both processes started on a busy
                # host, for a module that never moved.
                self.connected = False
                self.counters.module_lost += 1
                self.fault_message = (
                    f"module not answering: no state from node {cfg.node_id} for "
                    f"{age * 1e3:.1f} ms (OFF, so no fault: reconnects when frames return)"
                )
                return
            code = FaultCode.BUS_ERROR if self.bus_error else FaultCode.MODULE_LOST
            self.counters.module_lost += 1
            cause = f"; bus error: {self.bus_error}" if self.bus_error else ""
            message = (
                f"module lost: no state from node {cfg.node_id} for {age * 1e3:.1f} ms, "
                f"{self._unanswered} cycles unanswered (timeout "
                f"{cfg.effective_module_timeout * 1e3:.1f} ms){cause}; commanding it to hold"
            )
            if self.mode is Mode.FAULT:  # already safe (a module fault): note the loss
                self.host_fault = code
                self._set_fault_message(code, message)
            else:
                self._enter_fault(now, code, message)
            self._relatch_hold = True

    def cycle(self, now: float) -> list[tuple[int, bytes]]:
        """One control cycle at ``now`` (s): watchdog, then the frame(s) to send."""
        c = self.counters
        period = self.config.period
        on_time = True
        if self._last_cycle is not None:
            dt = now - self._last_cycle
            if dt > 1.5 * period:
                c.late_cycles += 1
                on_time = False
        else:
            dt = period
        self._last_cycle = now
        self._cycle_times.append(now)
        c.cycles += 1
        self._watchdog(now, on_time)
        self._check_command_expiry(now)
        frames = [self._cycle_frame(now, max(dt, 1e-6))]
        if self.connected:
            config_frame = self._config_frame(now)
            if config_frame is not None:
                frames.append(config_frame)
            brake_frame = self._safe_brake_frame(now)
            if brake_frame is not None:
                frames.append(brake_frame)
        for frame in frames:
            self._count_bits(now, *frame)
            self._record_sent(frame)
        c.tx_frames += len(frames)
        self.module.fresh_state = False
        return frames

    def _check_command_expiry(self, now: float) -> None:
        """TORQUE whose commander fell silent: COMMAND_EXPIRED, the safe state (PROTOCOL.md).

        Re-sending a stale torque is never what keeps the module's watchdog fed: a hung or
        dead commander leaves the joint held, then braked.
        """
        commanded = self._commanded_at
        if self.mode is not Mode.TORQUE or commanded is None:
            return
        age = now - commanded
        timeout = self.config.effective_command_timeout
        if age <= timeout:
            return
        self.counters.expired_commands += 1
        self._enter_fault(
            now,
            FaultCode.COMMAND_EXPIRED,
            f"command expired: no command for {age * 1e3:.1f} ms in TORQUE (timeout "
            f"{timeout * 1e3:.1f} ms): the commanding layer fell silent or hung; holding, "
            "then braking",
        )

    def shutdown_frames(self, now: float) -> list[tuple[int, bytes]]:
        """The last frames before the host goes (SIGINT, SIGTERM, a stop after a death).

        A module in an active mode is commanded to hold where it is, with the torque it carries
        as the feed-forward (bumpless); one that is off, braked, faulted or homing is commanded
        OFF. Then the host falls silent and the module's own watchdog takes over: it holds
        for ``module_hold_time``, then brakes (PROTOCOL.md, "Fault policy"). Nothing when the
        module was never heard.
        """
        if not self.connected:
            return []
        view = self.module
        active = view.firmware_mode in (Mode.POSITION, Mode.TORQUE)
        hold = {"position_setpoint": self._stopping_point(now)} if active else {}
        frames = []
        for _ in range(2):  # a module enters a new mode on the second of two (PROTOCOL.md)
            self._sequence = (self._sequence + 1) % codec.COMMAND_SEQUENCE_MODULO
            frame = codec.encode(
                Frame.COMMAND,
                self.config.node_id,
                mode=int(Mode.POSITION if active else Mode.OFF),
                sequence=self._sequence,
                state_reference=self.state_reference,
                feedforward_torque=self._clamp_torque(view.mean_torque) if active else 0.0,
                **hold,
            )
            self._record_sent(frame)
            self._count_bits(now, *frame)
            frames.append(frame)
        return frames

    def _home_pending(self) -> bool:
        return any(p.request is Request.HOME and p.result is None for p in self._pending.values())

    def _safe_wire_mode(self, now: float) -> Mode:
        """What the safe state commands now (PROTOCOL.md, "Fault policy")."""
        view = self.module
        since = self.fault_since if self.fault_since is not None else now
        if view.firmware_mode in (Mode.FAULT, Mode.HOMING):
            # the module stops by itself in FAULT (OFF, refused, keeps it braked if someone
            # clears it); a homing nobody here asked for is aborted
            return Mode.OFF
        if self.host_fault is FaultCode.NONE:
            # a module fault that was cleared behind the host's back: keep it braked
            return Mode.OFF
        if now - since < self.config.module_hold_time:
            return Mode.POSITION
        return Mode.OFF

    def _safe_brake_frame(self, now: float) -> tuple[int, bytes] | None:
        """In the safe state's OFF phase, engage a brake someone released (rate limited)."""
        view = self.module
        if (
            self.mode is not Mode.FAULT
            or view.firmware_mode != Mode.OFF
            or view.status & 1  # brake engaged
            or self._safe_wire_mode(now) is not Mode.OFF
            or now - self._brake_request_at < 0.1
        ):
            return None
        self._brake_request_at = now
        self._token = (self._token + 1) & 0xFF
        return codec.encode(
            Frame.REQUEST,
            self.config.node_id,
            request=int(Request.SET_BRAKE),
            token=self._token,
            argument=1,
        )

    def _follow_entry(self, now: float) -> None:
        """Until the module reports POSITION, hold where the joint is when the COMMAND lands.

        A joint that creeps in TORQUE (the module's torque loop integrating the few hundredths
        of a N·m between the entry's torque estimate and the true load) moves on between the
        ~/set_mode call and the module's entry. A hold target taken at the call lies behind it
        by the velocity times that delay (0.7 mrad on the shoulder), and the position loop's
        pull back to it stepped the output torque by 1.6-2.6 N·m. Each cycle until the module
        confirms the entry the target is the last measured position carried forward by the
        measured velocity over the measurement's age plus the one-way bus latency, so the
        loop starts at the joint and only has to stop it.
        """
        if self.module.firmware_mode == Mode.POSITION:
            self._position_entry = False  # entered: the target sent last is the hold
            return
        self.setpoint = self._stopping_point(now)

    def _stopping_point(self, now: float) -> float:
        """Where a joint stops when its module's position loop holds it from the next COMMAND.

        The last measured position carried forward by the measured velocity over the
        measurement's age plus the one-way bus latency (:meth:`_follow_entry`), plus the braking
        distance v|v| / (2 a) under the module's profile acceleration limit a: the module's
        POSITION entry starts its reference at the measured position and velocity and brakes it
        at a toward the target (PROTOCOL.md, COMMAND), so a target at the joint itself is
        overshot by that distance and the loop then pulls the joint back to it. With this
        target, and a fault during a hold keeping it (:meth:`_enter_fault`), the fault
        campaign's lost shoulder, whose abort holds the five other joints of the grasped arm
        mid-pull, went from 33.8 N at the knob to 23.0-34.7 N in eleven runs (pull 22.9 N).
        Within the joint limits.
        """
        view = self.module
        age = now - view.last_state if view.last_state is not None else 0.0
        one_way = 0.5 * sum(self.latencies) / len(self.latencies) if self.latencies else 0.0
        velocity = view.velocity
        ahead = view.position + velocity * max(0.0, min(age + one_way, 0.05))
        if view.acceleration_limit:
            ahead += velocity * abs(velocity) / (2.0 * view.acceleration_limit)
        cfg = self.config
        return min(max(ahead, cfg.position_min), cfg.position_max)

    def _cycle_frame(self, now: float, dt: float) -> tuple[int, bytes]:
        node = self.config.node_id
        rating = self.config.rated_torque
        view = self.module
        wire = None
        if self.mode is Mode.POSITION:
            wire = Mode.POSITION
            if self._position_entry:
                self._follow_entry(now)
            signals = {"position_setpoint": self.setpoint}
            self.torque_command = self._clamp_torque(view.motor_torque)
        elif self.mode is Mode.TORQUE:
            wire = Mode.TORQUE
            total = self.setpoint + self.feedforward
            if self.config.torque_friction_assist:
                # The PASSIVE compensator with the wanted torque as its feed-forward: the
                # friction compensation of PASSIVE (its strategy, its no-runaway margins) under
                # an active torque command.
                total = self.passive.update(view.position, view.velocity, view.torque, total, dt)
            total = min(max(total, -rating), rating)
            signals = {
                "torque_setpoint": total - self.feedforward,
                "torque_loop": int(self.config.torque_loop),
                "rest_leak": 0,
            }
            self.torque_command = total
        elif self.mode is Mode.PASSIVE:
            wire = Mode.TORQUE
            if self._passive_loop:
                torque = self.feedforward - self.passive.virtual_damping * view.velocity
            else:
                torque = self.passive.update(
                    view.position, view.velocity, view.torque, self.feedforward, dt
                )
            total = min(max(torque, -rating), rating)
            loop = int(self._passive_loop)
            signals = {"torque_setpoint": total, "torque_loop": loop, "rest_leak": loop}
            self.torque_command = total
        elif self.mode is Mode.OFF and not self._home_pending():
            # a COMMAND, not a heartbeat: it also takes back a command another sender slipped in
            # (not while a HOME request is on its way: COMMAND OFF would abort the homing)
            wire = Mode.OFF
            signals = {}
            self.torque_command = 0.0
        elif self.mode is Mode.FAULT:
            # the safe state: hold, then brake; never only heartbeats (PROTOCOL.md)
            wire = self._safe_wire_mode(now)
            signals = {"position_setpoint": self.hold_position} if wire is Mode.POSITION else {}
            self.torque_command = (
                self._clamp_torque(view.motor_torque) if wire is Mode.POSITION else 0.0
            )
        if wire is None:  # HOMING: the module moves by itself; keep its watchdog fed
            self._heartbeat_counter = (self._heartbeat_counter + 1) & 0xFF
            self.torque_command = 0.0
            return codec.encode(Frame.HOST_HEARTBEAT, node, counter=self._heartbeat_counter)
        self._sequence = (self._sequence + 1) % codec.COMMAND_SEQUENCE_MODULO
        self._sent_at[self._sequence] = now
        self._sent_mode[self._sequence] = int(wire)
        self._recent_sequences.append(self._sequence)
        if self.mode is Mode.FAULT:
            feedforward = self.hold_feedforward if wire is Mode.POSITION else 0.0
        elif self.mode in (Mode.PASSIVE, Mode.OFF):
            feedforward = 0.0
        else:
            feedforward = self.feedforward
        return codec.encode(
            Frame.COMMAND,
            node,
            mode=int(wire),
            sequence=self._sequence,
            state_reference=self.state_reference,
            feedforward_torque=feedforward,
            **signals,
        )

    @property
    def state_reference(self) -> int:
        """COMMAND.state_reference: the number of the newest STATE decoded (0 before any)."""
        number = self.module.state_number
        return 0 if number is None else number

    # ------------------------------------------------------------------ outputs
    def state(self) -> StateSnapshot:
        """Content of ~/state."""
        view = self.module
        status = int(view.status) & 0x7F
        if self.clamped:
            status |= STATUS_SETPOINT_CLAMPED
        if not self.connected or self.host_fault in HOST_LOSS_FAULTS:
            status |= STATUS_MODULE_LOST
        if self.bus_conflict:
            status |= STATUS_BUS_CONFLICT
        fault_code = (
            int(self.host_fault) if self.host_fault is not FaultCode.NONE else view.fault_code
        )
        return StateSnapshot(
            module=self.config.module,
            mode=int(self.mode),
            firmware_mode=int(view.firmware_mode),
            position=view.position,
            velocity=view.velocity,
            torque=view.torque,
            motor_current=view.motor_current,
            setpoint=self.setpoint,
            torque_command=self.torque_command,
            status=status,
            fault_code=fault_code,
            fault_message=self.fault_message,
            passive_strategy=self.passive_strategy if self.mode is Mode.PASSIVE else "",
        )

    def bus_load(self, now: float, window: float = 1.0) -> float:
        """Fraction of bus time used by the frames seen in the last ``window`` s."""
        return self.bus_meter.load(now, window)

    def cycle_rate(self) -> float:
        """Achieved cycle rate over the last second of cycles, Hz."""
        times = self._cycle_times
        if len(times) < 2 or times[-1] <= times[0]:
            return 0.0
        return (len(times) - 1) / (times[-1] - times[0])

    def latency_percentiles(self, samples: list[float] | None = None) -> tuple[float, float]:
        """Command-to-state latency (p50, p99), s; NaN before any sample.

        ``samples``: a copy of :attr:`latencies` taken earlier (default: the latencies now).
        """
        samples = list(self.latencies) if samples is None else samples
        # selected in numpy, not sorted(): the control loop may share this interpreter
        p50, p99 = nearest_rank(samples, (0.50, 0.99))
        return p50, p99

    def diagnostics(
        self,
        now: float,
        bus_load: float | None = None,
        latency: tuple[float, float] | None = None,
    ) -> tuple[int, str, dict[str, str]]:
        """(level 0 OK / 1 WARN / 2 ERROR, summary, key/values) for /diagnostics.

        ``bus_load`` and ``latency`` (p50, p99 in s) may be computed beforehand, outside the
        lock a node shares with its control thread; default: computed here.
        """
        view = self.module
        c = self.counters
        heartbeat_age = math.inf if view.last_heartbeat is None else now - view.last_heartbeat
        state_age = math.inf if view.last_state is None else now - view.last_state
        p50, p99 = self.latency_percentiles() if latency is None else latency
        load = self.bus_load(now) if bus_load is None else bus_load
        values = {
            "node_id": str(self.config.node_id),
            "mode": self.mode.name,
            "firmware_mode": _wire_name(view.firmware_mode),
            "fault_code": str(self.state().fault_code),
            "fault_message": self.fault_message,
            "heartbeat_age_s": f"{heartbeat_age:.3f}",
            "state_age_s": f"{state_age:.4f}",
            "bus_load": f"{load:.4f}",
            "cycle_rate_hz": f"{self.cycle_rate():.2f}",
            "latency_p50_ms": f"{p50 * 1e3:.3f}",
            "latency_p99_ms": f"{p99 * 1e3:.3f}",
            "bus_error": self.bus_error or "",
            "module_config": self.config_status,
            "bus_conflict": self.conflict_reason if self.bus_conflict else "",
            "torque_loop": "output torque sensor" if self.config.torque_loop else "open loop",
        }
        values.update({name: str(value) for name, value in vars(c).items()})
        if self.mode is Mode.FAULT or self.bus_error:
            level, summary = 2, self.fault_message or f"bus error: {self.bus_error}"
        elif not self.connected:
            level, summary = 1, self.fault_message
        elif heartbeat_age > 0.5:
            level, summary = 1, f"no module heartbeat for {heartbeat_age:.2f} s"
        else:
            level, summary = 0, f"{self.mode.name}"
        return level, summary, values


def _wire_name(mode: int) -> str:
    try:
        return Mode(mode).name
    except ValueError:
        return str(mode)
