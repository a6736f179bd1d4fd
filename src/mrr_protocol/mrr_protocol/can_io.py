"""Reading every queued frame of a python-can bus in one call, without blocking.

A driver or the emulated firmware reads the bus once per cycle. ``bus.recv(timeout=0)`` in a
loop does that for any python-can interface, and :class:`FrameReader` uses it, except on
``udp_multicast``. There every process on the bus receives every frame (about 4500 per second
with six modules at 250 Hz), and python-can's receive path (a ``select`` per frame, ancillary
data parsing, ``Message`` validation) costs 12–13 µs per frame on a 2-core machine, against
6–9 µs for reading the socket directly (``benchmarks/bench_receive_path.py``); at 4500 frames
a second in each of seven processes that difference is a tenth of the machine. For that
interface the reader therefore reads the same socket directly,
non-blocking, and unpacks python-can's own datagram format (a msgpack map of the ``Message``
fields, :func:`can.interfaces.udp_multicast.utils.pack_message`) with the kernel's
``SO_TIMESTAMPNS`` receive stamp. The test suite checks that both paths yield the same frames.

A datagram that is not a valid python-can frame (another program on the group, garbage) is
counted in :attr:`FrameReader.undecodable` and skipped; it is a bad frame, not a bus failure.
"""

from __future__ import annotations

import contextlib
import os
import select
import socket
import struct
import time
from dataclasses import dataclass

import can

try:  # python-can's udp_multicast needs msgpack; without it the interface cannot be used
    import msgpack
    from can.interfaces.udp_multicast import UdpMulticastBus
except ImportError:  # pragma: no cover - msgpack is in the lock
    msgpack = None
    UdpMulticastBus = None  # type: ignore[misc,assignment]

#: struct timespec as the kernel delivers it with SO_TIMESTAMPNS (see socket(7)).
_TIMESPEC = struct.Struct("@ll")
_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
#: Larger than any python-can udp_multicast datagram (a CAN FD frame packs to < 150 bytes).
_MAX_DATAGRAM = 4096


@dataclass(frozen=True, slots=True)
class RawFrame:
    """One received frame; ``timestamp`` is its receive time (epoch s minus the read's offset)."""

    arbitration_id: int
    data: bytes
    timestamp: float
    is_extended_id: bool
    is_error_frame: bool


#: Receive buffer asked for on a udp_multicast bus socket, bytes (the kernel caps it at
#: net.core.rmem_max). Every socket of the group also receives every frame sent on it, about
#: 4,500 a second for six modules at 250 Hz; the 212,992-byte default holds a few hundred
#: datagrams, i.e. under 0.1 s of traffic, and a reader stalled longer than that lost frames
#: (the kernel's RcvbufErrors counter rose by 780 during one `make demo`).
RECEIVE_BUFFER_BYTES = 4 * 1024 * 1024


def enlarge_receive_buffer(bus: can.BusABC, size: int = RECEIVE_BUFFER_BYTES) -> int | None:
    """Ask for a ``size``-byte receive buffer on ``bus``'s udp_multicast socket.

    Returns:
        The buffer the kernel granted, bytes (it reports twice what it books for data), or None
        when ``bus`` is not a udp_multicast bus (the other interfaces queue in python-can or
        the driver).
    """
    multicast = getattr(bus, "_multicast", None)
    if UdpMulticastBus is None or not isinstance(bus, UdpMulticastBus) or not multicast:
        return None
    sock = getattr(multicast, "_socket", None)
    if not isinstance(sock, socket.socket):
        return None
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, int(size))
    return int(sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF))


class FrameReader:
    """Non-blocking reader of everything a python-can bus has queued.

    Args:
        bus: an open python-can bus; the reader never closes it (:meth:`close` releases only
            the reader's own handle).
    """

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus
        self.undecodable = 0
        self._sock: socket.socket | None = None
        self._ancillary = 0
        multicast = getattr(bus, "_multicast", None)
        if UdpMulticastBus is not None and isinstance(bus, UdpMulticastBus) and multicast:
            original = getattr(multicast, "_socket", None)
            if isinstance(original, socket.socket):
                enlarge_receive_buffer(bus)
                # A second handle on the same socket, in non-blocking mode: python-can's own
                # handle keeps its send timeout, and reads here never wait.
                self._sock = socket.socket(
                    original.family,
                    original.type,
                    original.proto,
                    fileno=os.dup(original.fileno()),
                )
                self._sock.setblocking(False)
                if getattr(multicast, "timestamp_nanosecond", False):
                    self._ancillary = socket.CMSG_SPACE(_TIMESPEC.size)

    @property
    def fast_path(self) -> bool:
        """Whether the socket is read directly (udp_multicast) rather than via ``recv``."""
        return self._sock is not None

    def read(
        self, max_frames: int = 10_000, time_offset: float = 0.0, timeout: float = 0.0
    ) -> list[RawFrame]:
        """Every frame queued now, oldest first, at most ``max_frames``.

        Args:
            max_frames: most frames returned; the rest stay queued.
            time_offset: subtracted from every receive stamp (epoch seconds), e.g.
                ``time.time() - time.monotonic()`` for stamps on the monotonic clock.
            timeout: when nothing is queued, wait up to this long (s) for the first frame; 0
                never waits.

        Raises:
            can.CanError, OSError: the bus failed (the caller reopens it).
        """
        if self._sock is not None:
            if timeout > 0.0 and not select.select([self._sock], [], [], timeout)[0]:
                return []
            return self._read_udp(max_frames, time_offset)
        out: list[RawFrame] = []
        recv = self.bus.recv
        wait = max(0.0, timeout)
        for _ in range(max_frames):
            message = recv(timeout=wait)
            wait = 0.0
            if message is None:
                break
            out.append(
                RawFrame(
                    message.arbitration_id,
                    bytes(message.data),
                    message.timestamp - time_offset,
                    message.is_extended_id,
                    message.is_error_frame,
                )
            )
        return out

    def _read_udp(self, max_frames: int, time_offset: float) -> list[RawFrame]:
        sock = self._sock
        assert sock is not None
        out: list[RawFrame] = []
        ancillary = self._ancillary
        unpack = msgpack.unpackb
        for _ in range(max_frames):
            try:
                if ancillary:
                    datagram, cmsgs, _flags, _addr = sock.recvmsg(_MAX_DATAGRAM, ancillary)
                    stamp = _stamp(cmsgs)
                else:
                    datagram = sock.recv(_MAX_DATAGRAM)
                    stamp = time.time()
            except BlockingIOError:
                break
            try:
                fields = unpack(datagram, raw=False)
                frame = RawFrame(
                    int(fields["arbitration_id"]),
                    bytes(fields["data"]),
                    stamp - time_offset,
                    bool(fields.get("is_extended_id", True)),
                    bool(fields.get("is_error_frame", False)),
                )
            except (ValueError, TypeError, KeyError, AttributeError, msgpack.UnpackException):
                self.undecodable += 1
                continue
            out.append(frame)
        return out

    def close(self) -> None:
        """Release the reader's handle (the bus itself stays open)."""
        if self._sock is not None:
            with contextlib.suppress(OSError):
                self._sock.close()
            self._sock = None


def _stamp(cmsgs: list[tuple[int, int, bytes]]) -> float:
    for level, kind, payload in cmsgs:
        if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS:
            seconds, nanoseconds = _TIMESPEC.unpack(payload[: _TIMESPEC.size])
            return seconds + nanoseconds * 1e-9
    return time.time()
