"""Bit lengths of classic CAN 2.0A frames, for bus-load figures (see PROTOCOL.md).

A classic base-format data frame has 44 + 8·n fixed bits (SOF, 11-bit id, RTR, IDE, r0, DLC,
data, CRC-15, CRC delimiter, ACK slot and delimiter, 7-bit EOF) plus a 3-bit interframe space.
The 34 + 8·n bits from SOF to the end of the CRC are subject to bit stuffing: after five equal
bits the transmitter inserts one complementary bit.
"""

from __future__ import annotations

#: Bits that are never stuffed: CRC delimiter, ACK slot, ACK delimiter, EOF (7).
_UNSTUFFED_TAIL_BITS = 10
#: Interframe space (intermission) that separates consecutive frames.
INTERFRAME_BITS = 3
_CRC15_POLY = 0x4599


def worst_case_frame_bits(dlc: int) -> int:
    """Worst-case length of a base-format data frame including the interframe space.

    Args:
        dlc: number of data bytes, 0..8.

    Returns:
        Bits on the wire, counting the largest possible number of stuff bits,
        ⌊(34 + 8·n − 1)/4⌋ (Davis et al., "CAN schedulability analysis", 2007).
    """
    if not 0 <= dlc <= 8:
        raise ValueError(f"dlc {dlc} is outside 0..8")
    stuffable = 34 + 8 * dlc
    return stuffable + (stuffable - 1) // 4 + _UNSTUFFED_TAIL_BITS + INTERFRAME_BITS


def _bits(value: int, width: int) -> list[int]:
    return [(value >> (width - 1 - i)) & 1 for i in range(width)]


def _crc15(bits: list[int]) -> int:
    crc = 0
    for bit in bits:
        feedback = bit ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if feedback:
            crc ^= _CRC15_POLY
    return crc


def frame_bits(arbitration_id: int, data: bytes) -> int:
    """Exact length of one base-format data frame as transmitted, including stuff bits and IFS.

    Args:
        arbitration_id: 11-bit identifier.
        data: payload, 0..8 bytes.

    Returns:
        Bits on the wire for this particular frame (stuffing computed on its actual bits).
    """
    if not 0 <= arbitration_id <= 0x7FF:
        raise ValueError(f"arbitration id 0x{arbitration_id:X} is not an 11-bit id")
    if len(data) > 8:
        raise ValueError(f"{len(data)} data bytes; classic CAN carries at most 8")
    bits = [0, *_bits(arbitration_id, 11), 0, 0, 0, *_bits(len(data), 4)]
    for byte in data:
        bits.extend(_bits(byte, 8))
    bits.extend(_bits(_crc15(bits), 15))
    stuff = 0
    run_bit, run_length = bits[0], 0
    for bit in bits:
        if bit == run_bit:
            run_length += 1
        else:
            run_bit, run_length = bit, 1
        if run_length == 5:
            # The stuff bit is the complement and starts a new run of length 1.
            stuff += 1
            run_bit, run_length = 1 - bit, 1
    return len(bits) + stuff + _UNSTUFFED_TAIL_BITS + INTERFRAME_BITS


def bus_load(bits: int, interval: float, bitrate: float = 1_000_000.0) -> float:
    """Fraction of the bus time that ``bits`` occupy over ``interval`` seconds at ``bitrate``."""
    if interval <= 0.0:
        raise ValueError(f"interval {interval} s must be positive")
    return bits / (bitrate * interval)
