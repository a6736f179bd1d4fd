"""Bit lengths of classic CAN 2.0A frames, for bus-load figures (see PROTOCOL.md).

A classic base-format data frame has 44 + 8·n fixed bits (SOF, 11-bit id, RTR, IDE, r0, DLC,
data, CRC-15, CRC delimiter, ACK slot and delimiter, 7-bit EOF) plus a 3-bit interframe space.
The 34 + 8·n bits from SOF to the end of the CRC are subject to bit stuffing: after five equal
bits the transmitter inserts one complementary bit.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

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


# The stuffing rule as a state machine: the state is the value of the last bit on the wire and
# the length of the run it ends (1..4; a fifth equal bit is followed by a stuff bit, which
# starts a run of one of the other value), numbered value * 4 + length - 1; _START is the
# state before the first bit. _STUFF_STEP[state * 256 + byte] = (next state, stuff bits) for
# the eight bits of ``byte``, MSB first, so a frame is counted a byte at a time.
_START = 8


def _stuff_bit_step(state: int, bit: int) -> tuple[int, int]:
    if state == _START or bit != state // 4:
        return bit * 4, 0
    length = state % 4 + 2
    if length == 5:
        return (1 - bit) * 4, 1  # the stuff bit, of the other value, starts the next run
    return bit * 4 + length - 1, 0


def _stuff_byte_step(state: int, byte: int) -> tuple[int, int]:
    stuff = 0
    for shift in range(7, -1, -1):
        state, inserted = _stuff_bit_step(state, (byte >> shift) & 1)
        stuff += inserted
    return state, stuff


_STUFF_STEP = tuple(
    _stuff_byte_step(state, byte) for state in range(_START + 1) for byte in range(256)
)


def stuff_count(value: int, width: int) -> int:
    """Stuff bits inserted into the ``width``-bit value ``value`` sent MSB first.

    The same count as :func:`stuff_bits` of its binary text, a byte at a time.
    """
    state, stuff = _START, 0
    head = width % 8
    for shift in range(width - 1, width - head - 1, -1):
        state, inserted = _stuff_bit_step(state, (value >> shift) & 1)
        stuff += inserted
    table = _STUFF_STEP
    for shift in range(width - head - 8, -1, -8):
        state, inserted = table[state * 256 + ((value >> shift) & 0xFF)]
        stuff += inserted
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
    return width + 15 + stuff_count(stuffed, width + 15) + _UNSTUFFED_TAIL_BITS + INTERFRAME_BITS


def bus_load(bits: int, interval: float, bitrate: float = 1_000_000.0) -> float:
    """Fraction of the bus time that ``bits`` occupy over ``interval`` seconds at ``bitrate``."""
    if interval <= 0.0:
        raise ValueError(f"interval {interval} s must be positive")
    return bits / (bitrate * interval)


def frame_bits_many(arbitration_ids: Sequence[int], payloads: Sequence[bytes]) -> np.ndarray:
    """:func:`frame_bits` of many frames at once (the same exact counts), vectorised.

    A driver sees every frame of its bus, thousands per second; counting them one by one in
    Python cost more than the rest of its receive path. Frames of equal length are counted
    together: their bits form the rows of a matrix, and the byte-wise CRC-15 and the byte-wise
    stuffing state machine (the tables of :func:`crc15` and :func:`stuff_count`) advance one
    byte column at a time over all rows.

    Raises:
        ValueError: an id that is not 11-bit or a payload longer than 8 bytes.
    """
    count = len(arbitration_ids)
    if len(payloads) != count:
        raise ValueError(f"{count} ids but {len(payloads)} payloads")
    out = np.zeros(count, dtype=np.int64)
    if count == 0:
        return out
    ids = np.asarray(arbitration_ids, dtype=np.int64)
    lengths = np.fromiter((len(p) for p in payloads), dtype=np.int64, count=count)
    if ids.min() < 0 or ids.max() > 0x7FF:
        raise ValueError("arbitration ids must be 11-bit ids")
    if lengths.max() > 8:
        raise ValueError("classic CAN carries at most 8 data bytes")
    for n in np.unique(lengths).tolist():
        rows = np.flatnonzero(lengths == n)
        # SOF(0) | id(11) | RTR IDE r0 (0) | DLC(4): 19 bits, MSB first; SOF is bit 18 (= 0)
        header = (ids[rows] << 7) | n
        bits = ((header[:, None] >> np.arange(18, -1, -1)) & 1).astype(np.uint8)
        if n:
            data = np.frombuffer(b"".join(payloads[int(i)] for i in rows), dtype=np.uint8)
            bits = np.concatenate([bits, np.unpackbits(data.reshape(len(rows), n), axis=1)], 1)
        crc = _crc15_rows(bits)
        crc_bits = ((crc[:, None] >> np.arange(14, -1, -1)) & 1).astype(np.uint8)
        stuffable = np.concatenate([bits, crc_bits], axis=1)  # 34 + 8n bits
        out[rows] = (
            stuffable.shape[1]
            + _stuff_count_rows(stuffable)
            + _UNSTUFFED_TAIL_BITS
            + INTERFRAME_BITS
        )
    return out


_CRC15_TABLE_NP = np.array(_CRC15_TABLE, dtype=np.int64)
_STUFF_NEXT_NP = np.array([step[0] for step in _STUFF_STEP], dtype=np.int64)
_STUFF_COUNT_NP = np.array([step[1] for step in _STUFF_STEP], dtype=np.int64)
_BIT_STEP = [_stuff_bit_step(state, bit) for state in range(_START + 1) for bit in (0, 1)]
_BIT_NEXT_NP = np.array([step[0] for step in _BIT_STEP], dtype=np.int64)
_BIT_COUNT_NP = np.array([step[1] for step in _BIT_STEP], dtype=np.int64)


def _crc15_rows(bits: np.ndarray) -> np.ndarray:
    """CRC-15/CAN of each row of a 0/1 matrix (MSB first): leading bits, then whole bytes."""
    head = bits.shape[1] % 8
    crc = np.zeros(bits.shape[0], dtype=np.int64)
    for column in bits[:, :head].T.astype(np.int64):
        crc = ((crc << 1) & 0x7FFF) ^ ((column ^ (crc >> 14)) * _CRC15_POLY)
    for byte in np.packbits(bits[:, head:], axis=1).T.astype(np.int64):
        crc = ((crc << 8) & 0x7FFF) ^ _CRC15_TABLE_NP[((crc >> 7) ^ byte) & 0xFF]
    return crc


def _stuff_count_rows(bits: np.ndarray) -> np.ndarray:
    """Stuff bits of each row of a 0/1 matrix: :func:`stuff_count` on every row at once."""
    head = bits.shape[1] % 8
    state = np.full(bits.shape[0], _START, dtype=np.int64)
    stuff = np.zeros(bits.shape[0], dtype=np.int64)
    for column in bits[:, :head].T.astype(np.int64):
        index = state * 2 + column
        stuff += _BIT_COUNT_NP[index]
        state = _BIT_NEXT_NP[index]
    for byte in np.packbits(bits[:, head:], axis=1).T.astype(np.int64):
        index = state * 256 + byte
        stuff += _STUFF_COUNT_NP[index]
        state = _STUFF_NEXT_NP[index]
    return stuff
