"""The python-can side of a driver: a receive thread that survives everything, and reopening.

The thread timestamps every frame (``time.monotonic``) and queues it; the control cycle drains
the queue. Any python-can error or OS error on receive or send, and a bus-off error frame, is
reported through ``on_error`` and the bus is closed and reopened with exponential back-off.
No rclpy here: the node passes callbacks for reporting.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can

from mrr_joint_driver.driver_core import Backoff

#: SocketCAN error-frame class bit for bus-off (linux/can/error.h CAN_ERR_BUSOFF).
CAN_ERR_BUSOFF = 0x40


@dataclass(frozen=True)
class Received:
    """One received frame with its monotonic receive time, s."""

    arbitration_id: int
    data: bytes
    timestamp: float
    is_extended_id: bool
    is_error_frame: bool


class BusLink:
    """A python-can bus with a receive thread and automatic reopening.

    Args:
        bus_kwargs: arguments for ``can.Bus`` (interface, channel, bitrate, extra args).
        on_error: called with a message on every bus error (from either thread).
        on_reopen: called after the bus was reopened following an error.
        bus_factory: creates the bus (tests inject failures); defaults to ``can.Bus``.
        backoff: reopening schedule.
        recv_timeout: receive poll timeout, s (bounds shutdown latency).
    """

    def __init__(
        self,
        bus_kwargs: dict[str, Any],
        on_error: Callable[[str], None],
        *,
        on_reopen: Callable[[], None] | None = None,
        bus_factory: Callable[..., can.BusABC] | None = None,
        backoff: Backoff | None = None,
        recv_timeout: float = 0.05,
    ) -> None:
        self._kwargs = dict(bus_kwargs)
        self._on_error = on_error
        self._on_reopen = on_reopen or (lambda: None)
        self._factory = bus_factory or can.Bus
        self._backoff = backoff or Backoff()
        self._recv_timeout = recv_timeout
        self._queue: deque[Received] = deque(maxlen=100_000)
        self._lock = threading.Lock()
        self._bus: can.BusABC | None = None
        self._failed_once = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="can-rx", daemon=True)
        self.open_error: str | None = None

    def start(self) -> None:
        """Open the bus (errors are reported and retried) and start the receive thread."""
        self._open()
        self._thread.start()

    def _open(self) -> bool:
        try:
            bus = self._factory(**self._kwargs)
        except (can.CanError, OSError, ValueError, TypeError) as exc:
            self.open_error = f"cannot open bus {self._kwargs}: {exc}"
            self._on_error(self.open_error)
            self._failed_once = True
            return False
        with self._lock:
            self._bus = bus
        self.open_error = None
        self._backoff.reset()
        if self._failed_once:
            self._on_reopen()
        return True

    def _fail(self, message: str) -> None:
        self._on_error(message)
        self._failed_once = True
        with self._lock:
            bus, self._bus = self._bus, None
        if bus is not None:
            try:
                bus.shutdown()
            except (can.CanError, OSError) as exc:
                self._on_error(f"error while closing the bus: {exc}")

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                bus = self._bus
            if bus is None:
                if self._stop.wait(self._backoff.next_delay()):
                    return
                self._open()
                continue
            try:
                message = bus.recv(timeout=self._recv_timeout)
            except (can.CanError, OSError, ValueError) as exc:
                if not self._stop.is_set():
                    self._fail(f"receive failed: {exc}")
                continue
            if message is None:
                continue
            now = time.monotonic()
            self._queue.append(
                Received(
                    message.arbitration_id,
                    bytes(message.data),
                    now,
                    message.is_extended_id,
                    message.is_error_frame,
                )
            )
            if message.is_error_frame and message.arbitration_id & CAN_ERR_BUSOFF:
                self._fail("bus-off reported by the controller")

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

    def drain(self) -> list[Received]:
        """All frames received since the last call, oldest first."""
        out = []
        queue = self._queue
        while queue:
            out.append(queue.popleft())
        return out

    @property
    def is_open(self) -> bool:
        """Whether a bus is currently open."""
        return self._bus is not None

    def close(self) -> None:
        """Stop the thread (bounded by the receive timeout) and shut the bus down."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        with self._lock:
            bus, self._bus = self._bus, None
        if bus is not None:
            try:
                bus.shutdown()
            except (can.CanError, OSError) as exc:
                self._on_error(f"error while closing the bus: {exc}")
