"""Benchmark: per-frame cost of the CAN receive and accounting path; prints JSON.

    ./mrr exec -- python src/mrr_protocol/benchmarks/bench_receive_path.py

Measures, on this machine:
- reading frames from a udp_multicast bus with python-can's ``bus.recv(timeout=0)`` against
  :class:`mrr_protocol.can_io.FrameReader` (the direct socket read), µs per frame;
- the exact stuffed bit length one frame at a time (``frame_bits``) against all at once
  (``frame_bits_many``), µs per frame;
- ``codec.encode`` of a STATE and a STATUS frame, µs per frame.
"""

from __future__ import annotations

import json
import random
import time

import can
from mrr_protocol.bus_timing import frame_bits, frame_bits_many
from mrr_protocol.can_io import FrameReader
from mrr_protocol.codec import Frame

from mrr_protocol import codec

GROUP = "239.74.163.2"
BATCH = 150  # frames per burst: well inside a socket's receive buffer
BURSTS = 20


def _udp(port: int) -> can.BusABC:
    return can.Bus(interface="udp_multicast", channel=GROUP, port=port, hop_limit=0)


def _receive(port: int) -> dict[str, float]:
    sender, plain, direct = _udp(port), _udp(port), _udp(port)
    reader = FrameReader(direct)
    spent = {"python_can_recv": 0.0, "frame_reader": 0.0}
    counts = {"python_can_recv": 0, "frame_reader": 0}
    try:
        for burst in range(BURSTS):
            for i in range(BATCH):
                data = bytes([(burst + i) & 0xFF, 1, 2, 3, 4, 5, 6, 7])
                sender.send(can.Message(arbitration_id=0x182, data=data, is_extended_id=False))
            time.sleep(0.05)
            start = time.perf_counter()
            while plain.recv(timeout=0.0) is not None:
                counts["python_can_recv"] += 1
            spent["python_can_recv"] += time.perf_counter() - start
            start = time.perf_counter()
            counts["frame_reader"] += len(reader.read())
            spent["frame_reader"] += time.perf_counter() - start
    finally:
        reader.close()
        for bus in (sender, plain, direct):
            bus.shutdown()
    return {f"{name}_us_per_frame": 1e6 * spent[name] / max(1, counts[name]) for name in spent} | {
        f"{name}_frames": counts[name] for name in counts
    }


def _bits(count: int = 4500) -> dict[str, float]:
    rng = random.Random(1)
    ids = [rng.randrange(0x800) for _ in range(count)]
    payloads = [bytes(rng.randrange(256) for _ in range(8)) for _ in range(count)]
    frame_bits_many(ids[:10], payloads[:10])  # warm-up (numpy tables)
    start = time.perf_counter()
    one_by_one = [frame_bits(i, p) for i, p in zip(ids, payloads, strict=True)]
    single = time.perf_counter() - start
    start = time.perf_counter()
    batch = frame_bits_many(ids, payloads).tolist()
    many = time.perf_counter() - start
    assert batch == one_by_one
    return {
        "frame_bits_us_per_frame": 1e6 * single / count,
        "frame_bits_many_us_per_frame": 1e6 * many / count,
        "frames": count,
    }


def _encode(count: int = 20000) -> dict[str, float]:
    out = {}
    for frame, signals in (
        (Frame.STATE, {"position": 0.5, "velocity": 0.1, "torque": 3.0}),
        (
            Frame.STATUS,
            {
                "motor_current": 1.0,
                "motor_torque": 0.5,
                "command_sequence": 3,
                "state_sequence": 4,
                "mode": 1,
                "fault_code": 0,
                "status": 0,
            },
        ),
    ):
        start = time.perf_counter()
        for _ in range(count):
            codec.encode(frame, 1, **signals)
        out[f"encode_{frame.value}_us"] = 1e6 * (time.perf_counter() - start) / count
    return out


def main() -> None:
    """Run the three measurements and print one JSON document."""
    port = random.Random().randrange(20000, 60000)
    print(
        json.dumps(
            {"benchmark": "bench_receive_path"} | _receive(port) | _bits() | _encode(), indent=2
        )
    )


if __name__ == "__main__":
    main()
