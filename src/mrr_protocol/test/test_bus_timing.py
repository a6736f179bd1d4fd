"""Bit-length computations for bus load."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mrr_protocol.bus_timing import (
    bus_load,
    crc15,
    frame_bits,
    frame_bits_many,
    stuff_bits,
    stuff_count,
    worst_case_frame_bits,
)


def test_all_zero_frame_by_hand():
    # id 0, dlc 0: 19 zero header bits + CRC-15 of zeros (0) = 34 zeros -> 6 stuff bits;
    # + 10 tail bits + 3 IFS.
    assert frame_bits(0x000, b"") == 34 + 6 + 10 + 3


def test_worst_case_formula_values():
    # 47 + 8n fixed bits + floor((34 + 8n - 1) / 4) stuff bits
    assert worst_case_frame_bits(0) == 47 + 8
    assert worst_case_frame_bits(8) == 47 + 64 + 24


@settings(max_examples=500, deadline=None)
@given(arbitration_id=st.integers(0, 0x7FF), data=st.binary(max_size=8))
def test_exact_bits_between_unstuffed_and_worst_case(arbitration_id, data):
    bits = frame_bits(arbitration_id, data)
    assert 47 + 8 * len(data) <= bits <= worst_case_frame_bits(len(data))


def test_bad_arguments():
    with pytest.raises(ValueError, match="11-bit"):
        frame_bits(0x800, b"")
    with pytest.raises(ValueError, match="at most 8"):
        frame_bits(1, bytes(9))
    with pytest.raises(ValueError, match="positive"):
        bus_load(100, 0.0)
    assert bus_load(500_000, 1.0) == pytest.approx(0.5)


def _reference_frame_bits(arbitration_id: int, data: bytes) -> int:
    """Bit-by-bit reference: build the frame, CRC it bit-serially, stuff it bit by bit."""
    bits = [0] + [(arbitration_id >> (10 - i)) & 1 for i in range(11)] + [0, 0, 0]
    bits += [(len(data) >> (3 - i)) & 1 for i in range(4)]
    for byte in data:
        bits += [(byte >> (7 - i)) & 1 for i in range(8)]
    crc = 0
    for bit in bits:
        feedback = bit ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if feedback:
            crc ^= 0x4599
    bits += [(crc >> (14 - i)) & 1 for i in range(15)]
    stuffed, run_bit, run = 0, None, 0
    for bit in bits:
        run = run + 1 if bit == run_bit else 1
        run_bit = bit
        if run == 5:
            stuffed += 1
            run_bit, run = 1 - bit, 1
    return len(bits) + stuffed + 13


@settings(max_examples=1000, deadline=None)
@given(arbitration_id=st.integers(0, 0x7FF), data=st.binary(max_size=8))
def test_fast_frame_bits_equal_the_bitwise_reference(arbitration_id, data):
    assert frame_bits(arbitration_id, data) == _reference_frame_bits(arbitration_id, data)


def test_crc15_of_a_known_message():
    # CRC-15/CAN check value: the CRC of ASCII "123456789" is 0x059E
    assert crc15(int.from_bytes(b"123456789", "big"), 72) == 0x059E


@settings(max_examples=500, deadline=None)
@given(st.integers(min_value=0, max_value=(1 << 120) - 1), st.integers(min_value=1, max_value=120))
def test_stuff_count_equals_the_run_based_count(value, width):
    value &= (1 << width) - 1
    assert stuff_count(value, width) == stuff_bits(format(value, f"0{width}b"))


def test_many_frames_at_once_equal_one_by_one():
    rng = random.Random(11)
    ids = [rng.randrange(0x800) for _ in range(3000)] + [0, 0x7FF, 0x555]
    payloads = [bytes(rng.randrange(256) for _ in range(rng.randrange(9))) for _ in range(3000)]
    payloads += [b"", b"\xff" * 8, b"\x00" * 8]
    assert frame_bits_many(ids, payloads).tolist() == [
        frame_bits(i, p) for i, p in zip(ids, payloads, strict=True)
    ]
    assert frame_bits_many([], []).tolist() == []
    with pytest.raises(ValueError):
        frame_bits_many([0x800], [b""])
    with pytest.raises(ValueError):
        frame_bits_many([1], [bytes(9)])
