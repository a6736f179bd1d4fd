"""FrameReader: the direct udp_multicast path yields what python-can's own recv yields."""

from __future__ import annotations

import random
import socket
import time

import can
import pytest
from mrr_protocol.can_io import FrameReader, enlarge_receive_buffer

GROUP = "239.74.163.2"


@pytest.fixture
def port():
    return random.Random().randrange(20000, 60000)


def _udp(port: int) -> can.BusABC:
    return can.Bus(interface="udp_multicast", channel=GROUP, port=port, hop_limit=0)


def _frames(seed: int, n: int) -> list[can.Message]:
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        extended = rng.random() < 0.1
        out.append(
            can.Message(
                arbitration_id=rng.randrange(1 << (29 if extended else 11)),
                data=bytes(rng.randrange(256) for _ in range(rng.randrange(9))),
                is_extended_id=extended,
                is_error_frame=rng.random() < 0.05,
            )
        )
    return out


def _key(frame) -> tuple[int, bytes, bool, bool]:
    return (
        frame.arbitration_id,
        bytes(frame.data),
        frame.is_extended_id,
        frame.is_error_frame,
    )


def _read_until(reader: FrameReader, count: int, timeout: float = 3.0) -> list:
    out: list = []
    deadline = time.monotonic() + timeout
    while len(out) < count and time.monotonic() < deadline:
        out.extend(reader.read())
        time.sleep(0.002)
    return out


def test_direct_udp_path_matches_python_can_recv(port):
    sender, fast_bus, plain_bus = _udp(port), _udp(port), _udp(port)
    fast = FrameReader(fast_bus)
    assert fast.fast_path
    try:
        sent = _frames(seed=7, n=150)
        before = time.time()
        for message in sent:
            sender.send(message)
        got = _read_until(fast, len(sent))
        after = time.time()
        expected = []
        for _ in sent:
            message = plain_bus.recv(timeout=1.0)
            assert message is not None
            expected.append(message)
        assert [_key(m) for m in expected] == [_key(f) for f in got]
        assert [_key(m) for m in sent] == [_key(f) for f in got]
        # kernel receive stamps, in epoch seconds, in the window of the exchange
        assert all(before - 0.01 <= f.timestamp <= after + 0.01 for f in got)
        assert [f.timestamp for f in got] == sorted(f.timestamp for f in got)
    finally:
        fast.close()
        for bus in (sender, fast_bus, plain_bus):
            bus.shutdown()


def test_a_datagram_that_is_no_frame_is_counted_and_skipped(port):
    bus = _udp(port)
    reader = FrameReader(bus)
    sender = _udp(port)
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
    raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
    try:
        for garbage in (b"\xc1garbage", b"\x92\x01\x02", b"", b"\x81\xa4data\xc0"):
            raw.sendto(garbage, (GROUP, port))
        sender.send(can.Message(arbitration_id=0x181, data=b"\x01\x02", is_extended_id=False))
        got = _read_until(reader, 1)
        assert [(f.arbitration_id, f.data) for f in got] == [(0x181, b"\x01\x02")]
        assert reader.undecodable == 4
    finally:
        raw.close()
        reader.close()
        sender.shutdown()
        bus.shutdown()


def test_other_interfaces_read_through_recv():
    channel = f"can_io_{random.Random().random()}"
    a = can.Bus(interface="virtual", channel=channel)
    b = can.Bus(interface="virtual", channel=channel)
    reader = FrameReader(b)
    try:
        assert not reader.fast_path
        assert reader.read() == []
        for message in _frames(seed=3, n=20):
            a.send(message)
        got = reader.read()
        assert [f.arbitration_id for f in got] == [m.arbitration_id for m in _frames(3, 20)]
        assert reader.read() == []
    finally:
        reader.close()
        a.shutdown()
        b.shutdown()


def test_closing_the_reader_leaves_the_bus_open(port):
    bus, sender = _udp(port), _udp(port)
    reader = FrameReader(bus)
    reader.close()
    try:
        sender.send(can.Message(arbitration_id=0x123, data=b"", is_extended_id=False))
        message = bus.recv(timeout=1.0)
        assert message is not None and message.arbitration_id == 0x123
    finally:
        sender.shutdown()
        bus.shutdown()


def test_an_enlarged_receive_buffer_holds_a_burst_sent_while_nobody_reads(port):
    receiver, sender = _udp(port), _udp(port)
    try:
        granted = enlarge_receive_buffer(receiver)
        assert granted is not None and granted > 212_992  # above the kernel's default
        reader = FrameReader(receiver)
        burst = _frames(11, 2000)  # about 0.4 s of the demo bus; the default holds ~300
        for frame in burst:
            sender.send(frame)
        got = _read_until(reader, len(burst))
        assert [_key(f) for f in got] == [_key(f) for f in burst]
        reader.close()
    finally:
        receiver.shutdown()
        sender.shutdown()


def test_receive_buffer_only_applies_to_udp_multicast():
    bus = can.Bus(interface="virtual", channel="test_can_io_rcvbuf")
    try:
        assert enlarge_receive_buffer(bus) is None
    finally:
        bus.shutdown()
