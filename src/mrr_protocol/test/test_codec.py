"""Codec tests: byte-exact frames generated from the DBC, round trips, range handling."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mrr_protocol.codec import Frame, Parameter, Request
from mrr_protocol.exceptions import EncodeFailed, InvalidNodeId, MalformedFrame, UnknownFrameId

from mrr_protocol import codec

DB = codec.database()
MSG_FILE = Path(__file__).resolve().parents[2] / "mrr_msgs" / "msg" / "ModuleState.msg"


def _pack_reference(message, raw: dict[str, int]) -> bytes:
    """Independent little-endian bit packer driven only by the DBC signal layout."""
    word = 0
    for signal in message.signals:
        if signal.name not in raw:
            continue
        value = raw[signal.name]
        assert signal.byte_order == "little_endian"
        value &= (1 << signal.length) - 1  # two's complement for signed signals
        word |= value << signal.start
    return word.to_bytes(message.length, "little")


def _active_signals(message, mux_value: int | None):
    for signal in message.signals:
        if signal.multiplexer_ids is None or mux_value in signal.multiplexer_ids:
            yield signal


def _mux_values(message) -> list[int | None]:
    ids = sorted({i for s in message.signals for i in (s.multiplexer_ids or [])})
    if not message.is_multiplexed():
        return [None]
    # every declared multiplexer value, plus one that selects no signal (e.g. OFF / NONE)
    return sorted(set(ids) | {0})


def _raw_extremes(signal) -> list[int]:
    scale = signal.scale
    lo = math.ceil(round(signal.minimum / scale, 6))
    hi = math.floor(round(signal.maximum / scale, 6))
    return [lo, hi, (lo + hi) // 2, 1 if hi >= 1 else hi]


def _cases():
    for message in DB.messages:
        for mux in _mux_values(message):
            yield pytest.param(message.name, mux, id=f"{message.name}-mux{mux}")


@pytest.mark.parametrize(("name", "mux"), list(_cases()))
@pytest.mark.parametrize("node_id", [1, 42, 127])
def test_byte_exact_from_dbc(name, mux, node_id):
    message = DB.get_message_by_name(name)
    frame = Frame(name)
    mux_name = next((s.name for s in message.signals if s.is_multiplexer), None)
    for pick in range(4):
        raw: dict[str, int] = {}
        for signal in _active_signals(message, mux):
            raw[signal.name] = _raw_extremes(signal)[pick]
        if mux_name is not None:
            raw[mux_name] = mux
        physical = {
            n: raw[n] * DB.get_message_by_name(name).get_signal_by_name(n).scale for n in raw
        }
        arbitration_id, data = codec.encode(frame, node_id, **physical)
        assert arbitration_id == message.frame_id + node_id
        assert arbitration_id >> 7 == codec.function_code(frame)
        assert data == _pack_reference(message, raw)
        decoded = codec.decode(arbitration_id, data)
        assert decoded.frame is frame
        assert decoded.node_id == node_id


def test_ids_are_function_code_plus_node_id_and_never_collide():
    ids = {}
    for frame in Frame:
        for node_id in range(1, 128):
            arbitration_id = codec.arbitration_id(frame, node_id)
            assert arbitration_id <= 0x7FF
            assert arbitration_id not in ids, (frame, node_id, ids.get(arbitration_id))
            ids[arbitration_id] = (frame, node_id)
            assert codec.split_id(arbitration_id) == (frame, node_id)


def test_known_frame_bytes():
    # the COMMAND layout of PROTOCOL.md, assembled by hand: mode bits 0-3, sequence u6 bits
    # 6-11, state_reference u8 bits 12-19, position s28 (1e-6 rad) bits 20-47, ff s16 48-63
    arbitration_id, data = codec.encode(
        Frame.COMMAND,
        5,
        mode=1,
        sequence=3,
        state_reference=0xA5,
        position_setpoint=1.234567,
        feedforward_torque=-1.5,
    )
    word = 1 | 3 << 6 | 0xA5 << 12 | 1234567 << 20 | (-150 & 0xFFFF) << 48
    assert arbitration_id == 0x205
    assert data == word.to_bytes(8, "little")
    negative = codec.encode(
        Frame.COMMAND,
        5,
        mode=1,
        sequence=63,
        state_reference=255,
        position_setpoint=-1e-6,
        feedforward_torque=0.0,
    )[1]
    assert negative == (1 | 63 << 6 | 255 << 12 | (2**28 - 1) << 20).to_bytes(8, "little")


def test_command_ranges_and_status_interval_parameter():
    assert codec.signal_range(Frame.COMMAND, "sequence") == (0, codec.COMMAND_SEQUENCE_MODULO - 1)
    assert codec.signal_range(Frame.COMMAND, "state_reference") == (
        0,
        codec.STATE_SEQUENCE_MODULO - 1,
    )
    assert codec.signal_range(Frame.STATUS, "state_sequence") == (
        0,
        codec.STATE_SEQUENCE_MODULO - 1,
    )
    lowest, highest = codec.signal_range(Frame.COMMAND, "position_setpoint")
    assert lowest < -134.0 and highest > 134.0  # 21 turns each way: a multi-turn waist
    with pytest.raises(EncodeFailed):
        codec.encode(
            Frame.COMMAND, 5, mode=0, sequence=64, state_reference=0, feedforward_torque=0.0
        )
    for frame in (Frame.CONFIG_REQUEST, Frame.RESPONSE):
        signals = {"parameter": int(Parameter.STATUS_INTERVAL), "status_interval": 4}
        if frame is Frame.CONFIG_REQUEST:
            signals.update(operation=int(Request.CONFIG_WRITE), token=7)
        else:
            signals.update(request=int(Request.CONFIG_WRITE), token=7, result=0)
        out = codec.decode(*codec.encode(frame, 2, **signals)).signals
        assert out["parameter"] == Parameter.STATUS_INTERVAL and out["status_interval"] == 4


def test_status_flags_fold_into_mask():
    arbitration_id, data = codec.encode(
        Frame.STATUS,
        9,
        motor_current=0.0,
        motor_torque=0.0,
        mode=5,
        fault_code=1,
        status=0b0110001,
        command_sequence=0,
        state_sequence=0,
    )
    assert data[5] == 0b0110001
    assert codec.decode(arbitration_id, data).signals["status"] == 0b0110001


@pytest.mark.parametrize(
    ("arbitration_id", "extended"),
    [(0x000 + 1, False), (0x100 + 1, False), (0x181, True), (0x180, False), (0x800, False)],
)
def test_unknown_ids_raise(arbitration_id, extended):
    with pytest.raises(UnknownFrameId) as info:
        codec.decode(arbitration_id, bytes(8), is_extended_id=extended)
    assert info.value.arbitration_id == arbitration_id


def test_wrong_length_and_bad_multiplexer_are_malformed():
    with pytest.raises(MalformedFrame, match="2 bytes, expected 8") as info:
        codec.decode(0x181, b"\x01\x02")
    assert info.value.node_id == 1
    assert info.value.frame == "STATE"
    with pytest.raises(MalformedFrame, match="multiplexer"):
        codec.decode(0x201, bytes([7, 0, 0, 0, 0, 0, 0, 0]))


@pytest.mark.parametrize("node_id", [0, 128, -1])
def test_invalid_node_id(node_id):
    with pytest.raises(InvalidNodeId):
        codec.arbitration_id(Frame.STATE, node_id)


def test_encode_errors_explain():
    with pytest.raises(EncodeFailed, match="nan"):
        codec.encode(Frame.STATE, 1, position=math.nan, velocity=0.0, torque=0.0)
    with pytest.raises(EncodeFailed, match="torque"):
        codec.encode(Frame.STATE, 1, position=0.0, velocity=0.0, torque=400.0)
    with pytest.raises(EncodeFailed, match="unknown signal"):
        codec.encode(Frame.STATE, 1, position=0.0, velocity=0.0, torque=0.0, bogus=1)
    with pytest.raises(EncodeFailed):
        codec.encode(Frame.STATE, 1, position=0.0, velocity=0.0)


# --- hypothesis ---------------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(
    node_id=st.integers(1, 127),
    position=st.floats(-2147.0, 2147.0),
    velocity=st.floats(-32.7, 32.7),
    torque=st.floats(-327.0, 327.0),
)
def test_state_round_trip(node_id, position, velocity, torque):
    arbitration_id, data = codec.encode(
        Frame.STATE, node_id, position=position, velocity=velocity, torque=torque
    )
    out = codec.decode(arbitration_id, data).signals
    assert abs(out["position"] - position) <= 0.5e-6 + 1e-9
    assert abs(out["velocity"] - velocity) <= 0.5e-3 + 1e-9
    assert abs(out["torque"] - torque) <= 0.5e-2 + 1e-9


@settings(max_examples=300, deadline=None)
@given(
    mode=st.sampled_from([0, 1, 2]),
    sequence=st.integers(0, 63),
    reference=st.integers(0, 255),
    setpoint=st.floats(-134.0, 134.0),
    feedforward=st.floats(-327.0, 327.0),
)
def test_command_round_trip(mode, sequence, reference, setpoint, feedforward):
    signals = {
        "mode": mode,
        "sequence": sequence,
        "state_reference": reference,
        "feedforward_torque": feedforward,
    }
    if mode == 1:
        signals["position_setpoint"] = setpoint
    elif mode == 2:
        signals["torque_setpoint"] = setpoint
        signals["torque_loop"] = sequence & 1
        signals["rest_leak"] = (sequence >> 1) & 1
    arbitration_id, data = codec.encode(Frame.COMMAND, 3, **signals)
    out = codec.decode(arbitration_id, data).signals
    assert out["mode"] == mode
    assert out["sequence"] == sequence
    assert out["state_reference"] == reference
    for name, value in signals.items():
        scale = codec.signal_scale(Frame.COMMAND, name)
        assert abs(out[name] - value) <= scale / 2 + 1e-9


@settings(max_examples=200, deadline=None)
@given(
    parameter=st.sampled_from([p for p in codec.Parameter if p is not codec.Parameter.NONE]),
    fraction=st.floats(-1.0, 1.0),
)
def test_config_round_trip(parameter, fraction):
    lo, hi = codec.signal_range(Frame.CONFIG_REQUEST, parameter.signal)
    value = fraction * hi if fraction >= 0 else -fraction * lo
    arbitration_id, data = codec.encode(
        Frame.CONFIG_REQUEST,
        7,
        operation=codec.Request.CONFIG_WRITE,
        token=1,
        parameter=int(parameter),
        **{parameter.signal: value},
    )
    out = codec.decode(arbitration_id, data).signals
    assert out["parameter"] == parameter
    assert abs(out[parameter.signal] - value) <= codec.signal_scale(
        Frame.CONFIG_REQUEST, parameter.signal
    )


@settings(max_examples=200, deadline=None)
@given(torque=st.one_of(st.floats(327.68, 1e9), st.floats(-1e9, -327.69)))
def test_out_of_range_is_refused_not_wrapped(torque):
    with pytest.raises(EncodeFailed):
        codec.encode(Frame.STATE, 1, position=0.0, velocity=0.0, torque=torque)


@settings(max_examples=500, deadline=None)
@given(arbitration_id=st.integers(0, 0x7FF), data=st.binary(min_size=0, max_size=8))
def test_decode_of_garbage_raises_only_protocol_errors(arbitration_id, data):
    try:
        decoded = codec.decode(arbitration_id, data)
    except (UnknownFrameId, MalformedFrame):
        return
    assert decoded.node_id == arbitration_id & 0x7F
    assert len(data) == codec.frame_length(decoded.frame)


# --- DBC value tables agree with mrr_msgs/ModuleState.msg -----------------------------------


def _msg_constants(prefix: str) -> dict[str, int]:
    pattern = re.compile(rf"^\s*uint\d+\s+{prefix}_([A-Z_]+)\s*=\s*(\d+)")
    found = {}
    for line in MSG_FILE.read_text().splitlines():
        match = pattern.match(line)
        if match:
            found[match.group(1)] = int(match.group(2))
    assert found, f"no {prefix}_* constants in {MSG_FILE}"
    return found


def test_dbc_modes_agree_with_module_state_msg():
    modes = _msg_constants("MODE")
    for frame in (Frame.STATUS, Frame.EMCY, Frame.MODULE_HEARTBEAT):
        choices = DB.get_message_by_name(frame.value).get_signal_by_name("mode").choices
        table = {str(name): int(value) for value, name in choices.items()}
        # PASSIVE is a host mode on top of TORQUE; every wire mode exists in the .msg
        assert "PASSIVE" not in table
        for name, value in table.items():
            assert modes[name] == value, (frame, name)
        assert set(modes) - set(table) == {"PASSIVE"}
    command = DB.get_message_by_name("COMMAND").get_signal_by_name("mode").choices
    for value, name in command.items():
        assert modes[str(name)] == value
    # the one Mode enum is the .msg's MODE_* set; its wire subset is the DBC's value table
    assert {m.name: m.value for m in codec.Mode} == modes
    assert {m.name for m in codec.WIRE_MODES} == set(modes) - {"PASSIVE"}


def test_dbc_faults_agree_with_module_state_msg():
    faults = _msg_constants("FAULT")
    for frame in (Frame.EMCY, Frame.STATUS, Frame.MODULE_HEARTBEAT):
        choices = DB.get_message_by_name(frame.value).get_signal_by_name("fault_code").choices
        assert {str(name): int(value) for value, name in choices.items()} == faults
    assert {f.name: f.value for f in codec.FaultCode} == faults


def test_dbc_status_flags_agree_with_module_state_msg():
    flags = _msg_constants("STATUS")
    for bit, name in enumerate(codec.STATUS_FLAGS):
        assert flags[name.upper()] == 1 << bit
    # host-only flags sit above the module's bits
    assert flags["MODULE_LOST"] >= 1 << len(codec.STATUS_FLAGS)
    assert {name.upper(): bit for name, bit in codec.STATUS_BITS.items()} == flags
    for frame in (Frame.STATUS, Frame.EMCY, Frame.MODULE_HEARTBEAT):
        message = DB.get_message_by_name(frame.value)
        starts = [message.get_signal_by_name(name).start for name in codec.STATUS_FLAGS]
        assert starts == list(range(starts[0], starts[0] + len(starts)))


def test_per_node_database_is_loadable_by_cantools():
    import cantools

    text = codec.per_node_database([1, 2]).as_dbc_string()
    db = cantools.database.load_string(text, database_format="dbc")
    assert db.get_message_by_frame_id(0x182).name == "STATE_2"
