"""Bit-length computations for bus load."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mrr_protocol.bus_timing import bus_load, frame_bits, worst_case_frame_bits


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
