"""Work a control loop hands to another thread without ever waiting on it.

The arm controller's loop computes states and commands; publishing them (a DDS write each, tens
of microseconds) is the ROS side's business. The loop posts a callable per message
(:meth:`HandOff.post`) and flushes once per cycle (:meth:`HandOff.flush`); a publisher thread
runs the callables in order. Posting is a ``deque.append`` (atomic under the interpreter
lock) and the flush one ``Event.set``: neither blocks on the publisher thread, whatever it is
doing. A bounded queue keeps a stalled publisher from growing memory: beyond ``capacity`` posts
are dropped and counted (:attr:`HandOff.dropped`), never waited for.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable
from typing import Any

_LOG = logging.getLogger(__name__)


class HandOff:
    """A queue of callables run by one thread of its own (see the module docstring).

    Args:
        name: the thread's name.
        capacity: most callables waiting; more are dropped and counted.
        on_error: called with each exception a callable raised (the thread carries on).
    """

    def __init__(
        self,
        name: str = "handoff",
        capacity: int = 8192,
        on_error: Callable[[BaseException], None] | None = None,
    ) -> None:
        self._queue: deque[Callable[[], Any]] = deque()
        self._capacity = capacity
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._on_error = on_error
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        #: callables dropped because the queue was full
        self.dropped = 0
        #: callables run
        self.done = 0

    def post(self, work: Callable[[], Any]) -> None:
        """Queue ``work``; it runs after the next :meth:`flush` (or the thread's next wake)."""
        if len(self._queue) >= self._capacity:
            self.dropped += 1
            return
        self._queue.append(work)

    def flush(self) -> None:
        """Wake the thread for what was posted (once per cycle)."""
        if self._queue:
            self._wake.set()

    def start(self) -> None:
        """Start the thread."""
        self._thread.start()

    def stop(self, timeout: float = 1.0) -> None:
        """Run what is queued, then stop the thread."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout)

    def run_pending(self) -> int:
        """Run every queued callable on the calling thread; returns how many ran."""
        count = 0
        queue = self._queue
        while queue:
            try:
                work = queue.popleft()
            except IndexError:
                break
            try:
                work()
            except Exception as exc:  # one failed publish must not stop the others
                if self._on_error is not None:
                    self._on_error(exc)
                else:
                    _LOG.exception("hand-off work failed")
            count += 1
        self.done += count
        return count

    def _run(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(0.1)
            self._wake.clear()
            self.run_pending()
        self.run_pending()


class DeferredPublisher:
    """A publisher stand-in whose ``publish`` goes through a :class:`HandOff`.

    For a node whose cycle runs on the control loop: the message is built there, written to
    DDS on the hand-off's thread.
    """

    def __init__(self, publisher: Any, handoff: HandOff) -> None:
        self.publisher = publisher
        self._handoff = handoff

    def publish(self, msg: Any) -> None:
        """Publish ``msg`` from the hand-off's thread."""
        publish = self.publisher.publish
        self._handoff.post(lambda: publish(msg))
