"""The prepared bit packing (mrr_protocol.packing) against cantools on random frames."""

from __future__ import annotations

import random

import pytest
from mrr_protocol.packing import Layout

from mrr_protocol import codec

FRAMES = [frame for frame in codec.Frame]


def _message(frame: codec.Frame):
    return codec.database().get_message_by_name(frame.value)


@pytest.mark.parametrize("frame", FRAMES, ids=[f.value for f in FRAMES])
def test_every_protocol_frame_is_packed_here_not_left_to_cantools(frame) -> None:
    assert Layout(_message(frame)).supported


@pytest.mark.parametrize("frame", FRAMES, ids=[f.value for f in FRAMES])
def test_decode_matches_cantools_on_random_payloads(frame) -> None:
    rng = random.Random(7)
    message = _message(frame)
    layout = Layout(message)
    compared = 0
    for _ in range(400):
        payload = bytes(rng.randrange(256) for _ in range(message.length))
        ours = layout.decode(payload)
        try:
            theirs = dict(message.decode(payload, decode_choices=False, scaling=True))
        except Exception:  # cantools refuses it (an unlisted multiplexer value): so do we
            assert ours is None
            continue
        assert ours == theirs
        assert {k: type(v) for k, v in ours.items()} == {k: type(v) for k, v in theirs.items()}
        compared += 1
    # multiplexed frames: most random multiplexer values are no value of the frame
    assert compared >= (100 if not message.is_multiplexed() else 10)


@pytest.mark.parametrize("frame", FRAMES, ids=[f.value for f in FRAMES])
def test_encode_matches_cantools_on_random_values(frame) -> None:
    rng = random.Random(11)
    message = _message(frame)
    layout = Layout(message)
    for _ in range(300):
        payload = bytes(rng.randrange(256) for _ in range(message.length))
        try:
            values = dict(message.decode(payload, decode_choices=False, scaling=True))
        except Exception:
            continue
        ours = layout.encode(values)
        try:
            theirs = bytes(message.encode(values, scaling=True, padding=False, strict=True))
        except Exception:  # a raw value beyond the signal's DBC range: refused by both
            assert isinstance(ours, str) and "outside the DBC range" in ours
            continue
        assert ours == theirs


def test_encode_refuses_what_strict_cantools_refuses() -> None:
    layout = Layout(_message(codec.Frame.COMMAND))
    good = {"mode": 1, "sequence": 3, "state_reference": 9, "position_setpoint": 0.5}
    good["feedforward_torque"] = 1.0
    assert isinstance(layout.encode(good), bytes)
    assert "outside the DBC range" in layout.encode({**good, "feedforward_torque": 400.0})
    assert "expected the signals" in layout.encode({**good, "torque_setpoint": 1.0})
    missing = dict(good)
    del missing["sequence"]
    assert "expected the signals" in layout.encode(missing)
    assert "no number" in layout.encode({**good, "sequence": None})
