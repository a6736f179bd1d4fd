"""Bit lengths of classic CAN 2.0A frames, for bus-load figures (see PROTOCOL.md).

A classic base-format data frame has 44 + 8·n fixed bits (SOF, 11-bit id, RTR, IDE, r0, DLC,
data, CRC-15, CRC delimiter, ACK slot and delimiter, 7-bit EOF) plus a 3-bit interframe space.
The 34 + 8·n bits from SOF to the end of the CRC are subject to bit stuffing: after five equal
bits the transmitter inserts one complementary bit.
"""

from __future__ import annotations

import re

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


def _crc15_step(crc: int, byte: int) -> int:
    crc ^= byte << 7
    for _ in range(8):
        crc = ((crc << 1) ^ _CRC15_POLY) if crc & 0x4000 else (crc << 1)
        crc &= 0x7FFF
    return crc


#: Byte-wise CRC-15/CAN table (MSB first): crc' = (crc << 8) ^ TABLE[(crc >> 7) ^ byte].
_CRC15_TABLE = tuple(_crc15_step(0, byte) for byte in range(256))
_LONG_RUNS = re.compile(r"0{4,}|1{4,}")


def crc15(value: int, width: int) -> int:
    """CRC-15/CAN (polynomial 0x4599, initial 0) of a ``width``-bit value fed MSB first.

    This is the CAN frame check sequence when the bits run from SOF to the end of the data.
    """
    crc = 0
    head = width % 8
    for i in range(head - 1, -1, -1):  # leading bits that do not fill a byte
        feedback = ((value >> (width - head + i)) & 1) ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if feedback:
            crc ^= _CRC15_POLY
    for shift in range(width - head - 8, -1, -8):
        byte = (value >> shift) & 0xFF
        crc = ((crc << 8) & 0x7FFF) ^ _CRC15_TABLE[((crc >> 7) ^ byte) & 0xFF]
    return crc


def stuff_bits(bits: str) -> int:
    """Number of stuff bits a transmitter inserts into the bit string ``bits`` ("0"/"1").

    After five equal bits a complementary bit follows; stuff bits count towards the next run.
    Works on runs of equal bits: a run of L bits (plus a preceding stuff bit of the same value)
    gets ⌊L/5⌋ stuff bits, and one that ends exactly on a stuff bit hands it to the next run.
    """
    # Runs shorter than 4 can never be stuffed, even with a carried stuff bit: skip them.
    stuff = 0
    carry_at = -1
    for match in _LONG_RUNS.finditer(bits):
        start, end = match.span()
        length = end - start + (1 if start == carry_at else 0)
        inserted = length // 5
        stuff += inserted
        carry_at = end if inserted and length % 5 == 0 else -1
    return stuff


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
    n = len(data)
    if n > 8:
        raise ValueError(f"{n} data bytes; classic CAN carries at most 8")
    # SOF(0) | id(11) | RTR(0) IDE(0) r0(0) | DLC(4) | data(8n)
    width = 19 + 8 * n
    value = (arbitration_id << 7 | n) << (8 * n) | int.from_bytes(data, "big")
    stuffed = value << 15 | crc15(value, width)
    text = format(stuffed, f"0{width + 15}b")
    return width + 15 + stuff_bits(text) + _UNSTUFFED_TAIL_BITS + INTERFRAME_BITS


def bus_load(bits: int, interval: float, bitrate: float = 1_000_000.0) -> float:
    """Fraction of the bus time that ``bits`` occupy over ``interval`` seconds at ``bitrate``."""
    if interval <= 0.0:
        raise ValueError(f"interval {interval} s must be positive")
    return bits / (bitrate * interval)
