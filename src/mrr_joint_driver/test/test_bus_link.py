"""The polled receive path survives python-can errors and reopens the bus with back-off."""

from __future__ import annotations

import itertools
import random
import socket
import threading
import time

import can
import pytest
from can.interfaces.virtual import VirtualBus
from mrr_joint_driver.bus_link import CAN_ERR_BUSOFF, BusLink
from mrr_joint_driver.driver_core import Backoff

_channels = itertools.count()


def _wait(predicate, timeout=3.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return False


def _drain_until(link, predicate, timeout=3.0):
    """Drain like the control cycle does until ``predicate(frames)``; returns those frames."""
    frames = []

    def poll():
        frames.extend(link.drain())
        return predicate(frames)

    assert _wait(poll, timeout)
    return frames


class FlakyBus(VirtualBus):
    """A virtual bus whose receive fails once."""

    failures = 1

    def _recv_internal(self, timeout):
        if FlakyBus.failures > 0:
            FlakyBus.failures -= 1
            raise can.CanOperationError("simulated controller error")
        return super()._recv_internal(timeout)


@pytest.fixture
def channel():
    return f"test_bus_link_{next(_channels)}"


def test_open_failures_are_reported_and_retried(channel):
    errors, reopened = [], threading.Event()
    attempts = {"n": 0}

    def factory(**kwargs):
        attempts["n"] += 1
        if attempts["n"] <= 2:
            raise can.CanInitializationError("no such device")
        return can.Bus(**kwargs)

    link = BusLink(
        {"interface": "virtual", "channel": channel},
        errors.append,
        on_reopen=reopened.set,
        bus_factory=factory,
        backoff=Backoff(initial=0.01, factor=2.0, maximum=0.05),
    )
    link.start()
    try:
        assert not link.is_open
        _drain_until(link, lambda _: reopened.is_set())
        assert attempts["n"] == 3
        assert len(errors) == 2 and "no such device" in errors[0]
        peer = can.Bus(interface="virtual", channel=channel)
        sent = time.monotonic()
        peer.send(can.Message(arbitration_id=0x181, data=bytes(8), is_extended_id=False))
        frames = _drain_until(link, bool)
        assert frames[0].arbitration_id == 0x181
        # the stamp is the arrival time on the monotonic clock, not the time of the drain
        assert sent - 0.05 <= frames[0].timestamp <= time.monotonic()
        peer.shutdown()
    finally:
        link.close()


def test_receive_error_reopens_and_keeps_receiving(channel):
    errors, reopened = [], threading.Event()
    FlakyBus.failures = 1
    link = BusLink(
        {"channel": channel},
        errors.append,
        on_reopen=reopened.set,
        bus_factory=FlakyBus,
        backoff=Backoff(initial=0.01),
    )
    link.start()
    peer = can.Bus(interface="virtual", channel=channel)
    try:
        # the first reopening comes at once, in the same drain
        assert link.drain() == [] and link.is_open and reopened.is_set()
        assert "simulated controller error" in errors[0]
        peer.send(can.Message(arbitration_id=0x283, data=bytes(8), is_extended_id=False))
        _drain_until(link, lambda frames: any(f.arbitration_id == 0x283 for f in frames))
        assert link.send(0x203, bytes(8))
        assert peer.recv(timeout=1.0).arbitration_id == 0x203
    finally:
        peer.shutdown()
        link.close()


def test_bus_off_error_frame_triggers_reopen(channel):
    errors, reopened = [], threading.Event()
    link = BusLink(
        {"interface": "virtual", "channel": channel},
        errors.append,
        on_reopen=reopened.set,
        backoff=Backoff(initial=0.01),
    )
    link.start()
    peer = can.Bus(interface="virtual", channel=channel)
    try:
        peer.send(can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, data=bytes(8)))
        frames = _drain_until(link, bool)
        assert any(f.is_error_frame for f in frames)
        assert any("bus-off" in e for e in errors)
        # reopened at once: this cycle's frames still go out
        assert link.is_open and reopened.is_set()
        assert link.send(0x203, bytes(8))
        assert peer.recv(timeout=1.0).arbitration_id == 0x203
    finally:
        peer.shutdown()
        link.close()


def test_one_error_frame_is_counted_not_a_reopen_and_bus_off_reopens_at_once(channel):
    """Regression: one spoofed error frame used to close the bus for the 0.1 s back-off."""
    errors, opened = [], []

    def factory(**kwargs):
        opened.append(time.monotonic())
        return can.Bus(**kwargs)

    link = BusLink(
        {"interface": "virtual", "channel": channel},
        errors.append,
        bus_factory=factory,
        backoff=Backoff(initial=0.2),
    )
    link.start()
    peer = can.Bus(interface="virtual", channel=channel)
    try:
        # an error frame that is not bus-off (a stuff error, say): handed on, nothing reopened
        peer.send(can.Message(arbitration_id=0x08, is_error_frame=True, data=bytes(8)))
        frames = _drain_until(link, bool)
        assert frames[0].is_error_frame and errors == [] and len(opened) == 1
        time.sleep(1.05)  # bus.STABLE_TIME: the bus has been up long enough
        peer.send(can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, data=bytes(8)))
        _drain_until(link, bool)
        assert len(opened) == 2 and link.is_open  # first try at once
        # a second bus-off right after: now the back-off applies (0.2 s here)
        peer.send(can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, data=bytes(8)))
        _drain_until(link, bool)
        assert len(opened) == 2 and not link.is_open
        _wait(lambda: link.drain() == [] and link.is_open, 2.0)
        assert len(opened) == 3 and opened[2] - opened[1] >= 0.19
    finally:
        peer.shutdown()
        link.close()


def test_send_while_down_returns_false(channel):
    errors = []

    def factory(**kwargs):
        raise can.CanInitializationError("down")

    link = BusLink({"channel": channel}, errors.append, bus_factory=factory, backoff=Backoff(1.0))
    link.start()
    try:
        assert not link.is_open and link.drain() == []
        assert link.send(0x201, bytes(8)) is False
    finally:
        link.close()


def test_datagrams_that_are_no_frame_are_counted_once_and_do_not_fail_the_bus():
    port = random.Random().randrange(20000, 60000)
    kwargs = {"interface": "udp_multicast", "channel": "239.74.163.2", "port": port, "hop_limit": 0}
    errors = []
    link = BusLink(kwargs, errors.append)
    link.start()
    peer = can.Bus(**kwargs)
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
    raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
    try:
        raw.sendto(b"\xc1 not a frame", ("239.74.163.2", port))
        raw.sendto(b"", ("239.74.163.2", port))
        peer.send(can.Message(arbitration_id=0x181, data=bytes(8), is_extended_id=False))
        frames = _drain_until(link, bool)
        assert [f.arbitration_id for f in frames] == [0x181]
        assert link.take_undecodable() == 2
        assert link.take_undecodable() == 0
        assert link.is_open and errors == []
    finally:
        raw.close()
        peer.shutdown()
        link.close()
