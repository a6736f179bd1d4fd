"""Encode and decode MRR joint-module CAN frames through the DBC (cantools).

The DBC (``mrr_module.dbc`` beside this file) is the single source of truth. Its frame ids are
function-code bases; the id on the bus is ``base + node_id`` with a 7-bit node id, as in the
CANopen predefined connection set, so the function code is ``arbitration_id >> 7``.

Status flags travel as one-bit signals (readable by any DBC tool); the codec folds them into
one integer ``status`` whose bits equal the ``STATUS_*`` constants of ``mrr_msgs/ModuleState``.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources
from typing import Any, cast

import cantools
from cantools.database.can import Database, Message

from mrr_protocol.exceptions import (
    EncodeFailed,
    InvalidNodeId,
    MalformedFrame,
    ProtocolError,
    UnknownFrameId,
)
from mrr_protocol.packing import Layout

DBC_RESOURCE = "mrr_module.dbc"
NODE_ID_BITS = 7
NODE_ID_MASK = (1 << NODE_ID_BITS) - 1
MAX_NODE_ID = NODE_ID_MASK


class Frame(enum.Enum):
    """Frame kinds; the value is the DBC message name."""

    EMCY = "EMCY"
    STATE = "STATE"
    COMMAND = "COMMAND"
    STATUS = "STATUS"
    REQUEST = "REQUEST"
    RESPONSE = "RESPONSE"
    CONFIG_REQUEST = "CONFIG_REQUEST"
    HOST_HEARTBEAT = "HOST_HEARTBEAT"
    MODULE_HEARTBEAT = "MODULE_HEARTBEAT"


#: COMMAND.sequence counts modulo this (STATUS.command_sequence echoes it).
COMMAND_SEQUENCE_MODULO = 64
#: STATUS.state_sequence and COMMAND.state_reference count STATE frames modulo this.
STATE_SEQUENCE_MODULO = 256

#: Frames the host sends to a module; all others go from the module to the host.
HOST_TO_MODULE = frozenset(
    {Frame.COMMAND, Frame.REQUEST, Frame.CONFIG_REQUEST, Frame.HOST_HEARTBEAT}
)

#: One-bit status signals, in bit order: bit i of ``status`` is ``STATUS_FLAGS[i]``.
STATUS_FLAGS = (
    "brake_engaged",
    "homed",
    "limit_positive",
    "limit_negative",
    "watchdog_tripped",
    "holding",
    "setpoint_clamped",
)
#: Status bits the host adds above the module's own (``ModuleState.STATUS_*``): no state from
#: the module in time, and another sender on its ids.
HOST_STATUS_FLAGS = ("module_lost", "bus_conflict")
#: ``ModuleState.STATUS_<NAME>`` of every status bit, module's and host's, by lower-case name.
STATUS_BITS: dict[str, int] = {
    name: 1 << bit for bit, name in enumerate((*STATUS_FLAGS, *HOST_STATUS_FLAGS))
}


class Mode(enum.IntEnum):
    """Working modes of a joint module, numbered as ``mrr_msgs/ModuleState.MODE_*``.

    The one definition of the working modes: the drivers, the emulated firmware, the wrist node
    and the supervisor all use it. Every mode but ``PASSIVE`` is also a firmware mode on the
    wire (the DBC's ``mode`` value tables, :data:`WIRE_MODES`); ``PASSIVE`` is the host's: the
    driver runs it on the module's ``TORQUE`` mode with a friction feed-forward (thesis 2.2).
    """

    OFF = 0
    POSITION = 1
    TORQUE = 2
    PASSIVE = 3
    HOMING = 4
    FAULT = 5


class FaultCode(enum.IntEnum):
    """Fault codes of EMCY/STATUS (equal to ``ModuleState.FAULT_*``)."""

    NONE = 0
    HOST_WATCHDOG = 1
    HARD_LIMIT = 2
    OVER_TORQUE = 3
    ENCODER = 4
    TORQUE_SENSOR = 5
    OVER_TEMPERATURE = 6
    MODULE_LOST = 7
    BUS_ERROR = 8
    INJECTED = 9
    BUS_CONFLICT = 10
    COMMAND_EXPIRED = 11


class Request(enum.IntEnum):
    """REQUEST.request / RESPONSE.request codes."""

    HOME = 1
    SET_BRAKE = 2
    CLEAR_FAULT = 3
    CONFIG_READ = 16
    CONFIG_WRITE = 17


#: REQUEST.argument of a HOME request. Homing moves the joint on its own, so the module takes
#: the request only with this key (ASCII "H"), as CANopen's store command asks for its "save"
#: signature: a garbage or misaddressed REQUEST frame does not start a motion.
HOME_KEY = 0x48


class Result(enum.IntEnum):
    """RESPONSE.result codes."""

    OK = 0
    REFUSED = 1
    UNKNOWN_REQUEST = 2
    UNKNOWN_PARAMETER = 3
    OUT_OF_RANGE = 4


class Parameter(enum.IntEnum):
    """Configuration parameters (CONFIG_REQUEST/RESPONSE multiplexer); name = value signal."""

    NONE = 0
    RATED_TORQUE = 1
    POSITION_MIN = 2
    POSITION_MAX = 3
    WATCHDOG_TIMEOUT = 4
    HOLD_TIME = 5
    VELOCITY_LIMIT = 6
    ACCELERATION_LIMIT = 7
    STATE_PERIOD = 8
    HEARTBEAT_PERIOD = 9
    STATUS_INTERVAL = 10

    @property
    def signal(self) -> str:
        """Name of the DBC signal that carries this parameter's value."""
        return self.name.lower()


@dataclass(frozen=True)
class Decoded:
    """One decoded frame.

    Attributes:
        frame: frame kind.
        node_id: module node id, 1..127.
        signals: physical signal values (SI units as in the DBC); status flags folded into
            ``status`` (int) for frames that carry them.
    """

    frame: Frame
    node_id: int
    signals: dict[str, Any]


@cache
def database() -> Database:
    """The protocol database, loaded once from the package data."""
    text = resources.files("mrr_protocol").joinpath(DBC_RESOURCE).read_text(encoding="utf-8")
    db = cantools.database.load_string(text, database_format="dbc")
    if not isinstance(db, Database):  # a DBC file always loads as a CAN database
        raise ProtocolError(f"{DBC_RESOURCE} is not a CAN database")
    return db


def _value_table(frame: Frame, signal: str) -> dict[int, str]:
    """The DBC value table of ``signal`` in ``frame``: wire number -> name."""
    choices = database().get_message_by_name(frame.value).get_signal_by_name(signal).choices
    return {int(number): str(name) for number, name in (choices or {}).items()}


def _wire_modes() -> frozenset[Mode]:
    """The firmware modes, read from the STATUS frame's ``mode`` value table of the DBC.

    Raises:
        ProtocolError: the DBC names a mode number or name that :class:`Mode` does not have.
    """
    modes = set()
    for number, name in _value_table(Frame.STATUS, "mode").items():
        if number not in Mode._value2member_map_ or Mode(number).name != name:
            raise ProtocolError(f"DBC mode {number} '{name}' is not Mode.{name} = {number}")
        modes.add(Mode(number))
    return frozenset(modes)


#: Modes a module's firmware runs and reports on the wire (all but the host's PASSIVE).
WIRE_MODES: frozenset[Mode] = _wire_modes()


def dbc_text() -> str:
    """Text of the DBC file as installed."""
    return resources.files("mrr_protocol").joinpath(DBC_RESOURCE).read_text(encoding="utf-8")


@cache
def _message(frame: Frame) -> Message:
    return database().get_message_by_name(frame.value)


@cache
def _layout(frame: Frame) -> Layout:
    """The frame's bit packing (:mod:`mrr_protocol.packing`), prepared once."""
    return Layout(_message(frame))


@dataclass(frozen=True)
class _EncodePlan:
    """What :func:`encode` checks for one frame kind, prepared once from the DBC.

    ``ranges`` is None for frames that cantools must check itself (multiplexed frames, value
    tables on scaled signals); otherwise (name, lowest, highest, value-table numbers) per
    signal, with cantools' own tolerance of a millionth of the scale, checked here so that
    cantools can encode with ``strict=False``: its strict check costs more than the encoding
    (the emulated firmware sends thousands of frames a second). As in cantools, a number of
    the signal's value table passes whatever its range.
    """

    known: frozenset[str]
    ranges: tuple[tuple[str, float, float, frozenset[int]], ...] | None


@cache
def _encode_plan(frame: Frame) -> _EncodePlan:
    message = _message(frame)
    known = frozenset(signal.name for signal in message.signals)

    def identity(signal: Any) -> bool:
        return signal.conversion.scale == 1 and signal.conversion.offset == 0

    simple = not message.is_multiplexed() and all(
        identity(signal) or not signal.conversion.choices for signal in message.signals
    )
    ranges = None
    if simple:
        ranges = tuple(
            (
                signal.name,
                -math.inf
                if signal.minimum is None
                else signal.minimum - abs(signal.conversion.scale) * 1e-6,
                math.inf
                if signal.maximum is None
                else signal.maximum + abs(signal.conversion.scale) * 1e-6,
                frozenset(int(k) for k in (signal.conversion.choices or {})),
            )
            for signal in message.signals
        )
    return _EncodePlan(known, ranges)


@cache
def _by_function_code() -> dict[int, Frame]:
    table: dict[int, Frame] = {}
    for frame in Frame:
        base = _message(frame).frame_id
        if base & NODE_ID_MASK:
            raise ValueError(f"DBC frame {frame.value} id 0x{base:X} is not a function-code base")
        table[base >> NODE_ID_BITS] = frame
    return table


@cache
def _has_flags(frame: Frame) -> bool:
    names = {signal.name for signal in _message(frame).signals}
    return all(flag in names for flag in STATUS_FLAGS)


def _check_node(node_id: int) -> None:
    if not isinstance(node_id, int) or not 1 <= node_id <= MAX_NODE_ID:
        raise InvalidNodeId(node_id)


def function_code(frame: Frame) -> int:
    """4-bit function code of a frame kind (``arbitration_id >> 7``)."""
    return _message(frame).frame_id >> NODE_ID_BITS


def arbitration_id(frame: Frame, node_id: int) -> int:
    """11-bit id of ``frame`` for ``node_id`` (function-code base + node id)."""
    _check_node(node_id)
    return _message(frame).frame_id + node_id


def split_id(arbitration_id: int, is_extended_id: bool = False) -> tuple[Frame, int]:
    """Frame kind and node id of an arbitration id.

    Raises:
        UnknownFrameId: extended id, node id 0, or a function code the DBC does not define.
    """
    if is_extended_id or not 0 <= arbitration_id <= 0x7FF:
        raise UnknownFrameId(arbitration_id, "not an 11-bit base-format id")
    frame = _by_function_code().get(arbitration_id >> NODE_ID_BITS)
    if frame is None:
        raise UnknownFrameId(
            arbitration_id, f"function code {arbitration_id >> NODE_ID_BITS} is not in the DBC"
        )
    node_id = arbitration_id & NODE_ID_MASK
    if node_id == 0:
        raise UnknownFrameId(arbitration_id, f"{frame.value} with node id 0")
    return frame, node_id


def frame_length(frame: Frame) -> int:
    """Data length code (bytes) of a frame kind."""
    return _message(frame).length


def flags_to_status(signals: dict[str, Any]) -> int:
    """Fold one-bit flag signals into a ``STATUS_*`` bit mask."""
    return sum(1 << bit for bit, name in enumerate(STATUS_FLAGS) if signals.get(name))


def status_to_flags(status: int) -> dict[str, int]:
    """Split a ``STATUS_*`` bit mask into the one-bit flag signals (bits above 6 are host-only)."""
    return {name: (status >> bit) & 1 for bit, name in enumerate(STATUS_FLAGS)}


def encode(frame: Frame, node_id: int, **signals: Any) -> tuple[int, bytes]:
    """Encode a frame.

    Args:
        frame: frame kind.
        node_id: module node id, 1..127.
        **signals: physical values by DBC signal name; for frames with status flags a
            ``status`` bit mask may replace the flag signals. Multiplexed frames take the
            multiplexer and only the signals it selects.

    Returns:
        (arbitration id, payload bytes).

    Raises:
        InvalidNodeId: bad node id.
        EncodeFailed: a missing, unknown, non-finite or out-of-range signal.
    """
    _check_node(node_id)
    message = _message(frame)
    values = dict(signals)
    if _has_flags(frame):
        status = values.pop("status", None)
        if status is not None:
            values.update(status_to_flags(int(status)))
        for flag in STATUS_FLAGS:
            values.setdefault(flag, 0)
    for name, value in values.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise EncodeFailed(frame.value, f"signal {name!r} is {value}")
    plan = _encode_plan(frame)
    if not plan.known.issuperset(values):
        unknown = sorted(set(values) - plan.known)
        raise EncodeFailed(
            frame.value, f"unknown signal(s) {unknown}; the DBC has {sorted(plan.known)}"
        )
    strict = plan.ranges is None
    if plan.ranges is not None:
        missing = sorted(plan.known - set(values))
        if missing:
            raise EncodeFailed(frame.value, f"missing signal(s) {missing}")
        for name, lowest, highest, table in plan.ranges:
            value = values[name]
            if isinstance(value, str) and table:
                strict = True  # a value-table name: cantools resolves and checks it
                continue
            try:
                inside = lowest <= value <= highest or value in table
            except TypeError:
                raise EncodeFailed(
                    frame.value, f"signal {name!r} = {value!r} is no number"
                ) from None
            if not inside:
                raise EncodeFailed(
                    frame.value, f"signal {name!r} = {value} is outside the DBC range"
                )
    packed = _layout(frame).encode(values)
    if isinstance(packed, bytes):
        return message.frame_id + node_id, packed
    if isinstance(packed, str):
        raise EncodeFailed(frame.value, packed)
    try:
        data = message.encode(values, scaling=True, padding=False, strict=strict)
    except (cantools.database.EncodeError, KeyError, ValueError, TypeError) as exc:
        raise EncodeFailed(frame.value, str(exc)) from exc
    return message.frame_id + node_id, bytes(data)


def decode(arbitration_id: int, data: bytes, is_extended_id: bool = False) -> Decoded:
    """Decode one frame received from the bus.

    Raises:
        UnknownFrameId: the id is not one of the protocol's.
        MalformedFrame: the id is known but the payload is not (wrong length, bad multiplexer).
    """
    frame, node_id = split_id(arbitration_id, is_extended_id)
    message = _message(frame)
    payload = bytes(data)
    if len(payload) != message.length:
        raise MalformedFrame(
            frame.value, node_id, payload, f"{len(payload)} bytes, expected {message.length}"
        )
    fast = _layout(frame).decode(payload)
    if fast is not None:
        signals: dict[str, Any] = fast
    else:
        try:
            values = message.decode(payload, decode_choices=False, scaling=True)
        except (cantools.database.DecodeError, KeyError, ValueError) as exc:
            raise MalformedFrame(frame.value, node_id, payload, str(exc)) from exc
        signals = dict(cast("Mapping[str, Any]", values))
    if _has_flags(frame):
        signals["status"] = flags_to_status(signals)
        for flag in STATUS_FLAGS:
            del signals[flag]
    return Decoded(frame=frame, node_id=node_id, signals=signals)


@cache
def signal_range(frame: Frame, name: str) -> tuple[float, float]:
    """(minimum, maximum) physical value of a signal as the DBC declares it."""
    signal = _message(frame).get_signal_by_name(name)
    if signal.minimum is None or signal.maximum is None:
        raise ProtocolError(f"the DBC gives {frame.value}.{name} no range")
    return float(signal.minimum), float(signal.maximum)


def signal_scale(frame: Frame, name: str) -> float:
    """Physical value of one least significant bit of a signal."""
    return float(_message(frame).get_signal_by_name(name).scale)


def per_node_database(node_ids: list[int]) -> Database:
    """A copy of the DBC with concrete frame ids for the given nodes, for bus analysers.

    Message names get a ``_<node_id>`` suffix (e.g. ``STATE_3``).
    """
    combined = cantools.database.can.Database()
    for node_id in node_ids:
        _check_node(node_id)
        copy = cantools.database.load_string(dbc_text(), database_format="dbc")
        if not isinstance(copy, Database):  # a DBC file always loads as a CAN database
            raise ProtocolError(f"{DBC_RESOURCE} is not a CAN database")
        for message in copy.messages:
            message.frame_id = message.frame_id + node_id
            message.name = f"{message.name}_{node_id}"
            combined.messages.append(message)
    combined.refresh()
    return combined


def main(argv: list[str] | None = None) -> int:
    """Print the DBC with concrete ids for node ids given on the command line (e.g. 1 2 3)."""
    import argparse

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("node_ids", type=int, nargs="+", help="node ids 1..127")
    args = parser.parse_args(argv)
    print(per_node_database(args.node_ids).as_dbc_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
