"""The python-can side of a driver: polled receive that survives everything, and reopening.

There is no receive thread. The control cycle calls :meth:`BusLink.drain` once per cycle, which
reads every frame the bus has queued without blocking (:class:`mrr_protocol.can_io.FrameReader`).
On udp_multicast every socket receives every frame of the bus (thousands per second at 250 Hz);
a receive thread woke, took the GIL and went back to sleep once per frame. The socket (or
python-can's queue) buffers the frames of one cycle; the kernel or the interface stamps each
frame on arrival, and :meth:`drain` converts that stamp to ``time.monotonic``, so latencies and
the host-side watchdog still see when a frame arrived, not when it was read.

Any python-can error or OS error on receive or send, and a bus-off error frame, is reported
through ``on_error``; the bus is closed and reopened. The first reopening comes at once, in the
same call: on an interface that recovers quickly (udp_multicast, virtual, a SocketCAN controller
with a short ``restart-ms``) the cycle's frames still go out and the module's watchdog does not
trip. Only the retries after it wait an exponential back-off, attempted from :meth:`drain` when
the delay has passed (never blocking the cycle); a failure is retried at once again only
:data:`STABLE_TIME` after the last one that was. Any other error frame is the core's to count
(``DriverCore.on_frame``). No rclpy here: the node passes callbacks for reporting.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable
from typing import Any

import can
from mrr_protocol.can_io import FrameReader, RawFrame

from mrr_joint_driver.driver_core import Backoff

#: SocketCAN error-frame class bit for bus-off (linux/can/error.h CAN_ERR_BUSOFF).
CAN_ERR_BUSOFF = 0x40

#: A frame stamp further than this from "now" (s) is not trusted; the read time is used.
STAMP_TOLERANCE = 1.0

#: A failure is retried at once only this long (s) after the last one that was; a bus that
#: fails again sooner (a flood of bus-off frames) is retried with back-off.
STABLE_TIME = 1.0


#: One received frame; ``timestamp`` is its arrival time on the ``time.monotonic`` clock, s.
Received = RawFrame


class BusLink:
    """A python-can bus read by polling, with automatic reopening.

    Args:
        bus_kwargs: arguments for ``can.Bus`` (interface, channel, bitrate, extra args).
        on_error: called with a message on every bus error.
        on_reopen: called after the bus was reopened following an error.
        bus_factory: creates the bus (tests inject failures); defaults to ``can.Bus``.
        backoff: reopening schedule.
        max_frames: most frames read by one :meth:`drain` (bounds the cycle under a flood;
            the rest stay queued for the next cycle).
    """

    def __init__(
        self,
        bus_kwargs: dict[str, Any],
        on_error: Callable[[str], None],
        *,
        on_reopen: Callable[[], None] | None = None,
        bus_factory: Callable[..., can.BusABC] | None = None,
        backoff: Backoff | None = None,
        max_frames: int = 5000,
    ) -> None:
        self._kwargs = dict(bus_kwargs)
        self._on_error = on_error
        self._on_reopen = on_reopen or (lambda: None)
        self._factory = bus_factory or can.Bus
        self._backoff = backoff or Backoff()
        self._max_frames = max_frames
        # send() may be called from another thread than drain() (a service answering)
        self._lock = threading.Lock()
        self._bus: can.BusABC | None = None
        self._reader: FrameReader | None = None
        # datagrams that were no python-can frame at all (udp_multicast), from closed readers
        self._undecodable_closed = 0
        self._undecodable_taken = 0
        self._failed_once = False
        self._retry_at = 0.0
        self._immediate_at = -float("inf")
        self._closed = False
        self.open_error: str | None = None

    def start(self) -> None:
        """Open the bus; a failure is reported and retried by later :meth:`drain` calls."""
        self._open()

    def _open(self) -> bool:
        try:
            bus = self._factory(**self._kwargs)
        except (can.CanError, OSError, ValueError, TypeError) as exc:
            self.open_error = f"cannot open bus {self._kwargs}: {exc}"
            self._on_error(self.open_error)
            self._failed_once = True
            self._retry_at = time.monotonic() + self._backoff.next_delay()
            return False
        with self._lock:
            self._bus = bus
            self._reader = FrameReader(bus)
        self.open_error = None
        if self._failed_once:
            self._on_reopen()
        return True

    def _fail(self, message: str) -> None:
        self._on_error(message)
        self._failed_once = True
        now = time.monotonic()
        self._shutdown()
        if now - self._immediate_at >= STABLE_TIME:
            # no failure was retried at once lately: retry this one now, and let the back-off
            # of any retries after it start from its first delay
            self._immediate_at = now
            self._backoff.reset()
            if not self._closed:
                self._open()
            return
        self._retry_at = now + self._backoff.next_delay()

    def _shutdown(self) -> None:
        with self._lock:
            bus, self._bus = self._bus, None
            reader, self._reader = self._reader, None
        if reader is not None:
            self._undecodable_closed += reader.undecodable
            reader.close()
        if bus is not None:
            try:
                bus.shutdown()
            except (can.CanError, OSError) as exc:
                self._on_error(f"error while closing the bus: {exc}")

    def drain(self) -> list[Received]:
        """Every frame received since the last call, oldest first; never blocks.

        With the bus down, reopens it once the back-off delay has passed.
        """
        reader = self._reader
        if reader is None:
            if not self._closed and time.monotonic() >= self._retry_at:
                self._open()
            return []
        # frame stamps are epoch seconds (kernel, interface or python-can's own time.time())
        offset = time.time() - time.monotonic()
        try:
            frames = reader.read(self._max_frames, offset)
        except (can.CanError, OSError, ValueError) as exc:
            self._fail(f"receive failed: {exc}")
            return []
        now = time.monotonic()
        oldest = now - STAMP_TOLERANCE
        for k, frame in enumerate(frames):
            if not oldest <= frame.timestamp <= now:  # a clock step, or no stamp at all
                frames[k] = dataclasses.replace(frame, timestamp=now)
            if frame.is_error_frame and frame.arbitration_id & CAN_ERR_BUSOFF:
                self._fail("bus-off reported by the controller")
                return frames[: k + 1]
        return frames

    def take_undecodable(self) -> int:
        """Datagrams that were no python-can frame at all, since the last call."""
        reader = self._reader
        total = self._undecodable_closed + (reader.undecodable if reader is not None else 0)
        count, self._undecodable_taken = total - self._undecodable_taken, total
        return count

    def send(self, arbitration_id: int, data: bytes) -> bool:
        """Send one base-format frame; False (and reported) if the bus is down or send fails."""
        with self._lock:
            bus = self._bus
        if bus is None:
            return False
        try:
            bus.send(
                can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False),
                timeout=0.01,
            )
        except (can.CanError, OSError, ValueError) as exc:
            self._fail(f"send failed: {exc}")
            return False
        return True

    @property
    def is_open(self) -> bool:
        """Whether a bus is currently open."""
        return self._bus is not None

    def close(self) -> None:
        """Shut the bus down; no reopening after this."""
        self._closed = True
        self._shutdown()
