"""Calls from the executor's threads into a control loop's state, run by the loop itself.

A node whose core a control loop steps (a joint driver, the wrist, the supervisor) reaches that
core from its service, parameter, action and diagnostics callbacks through a :class:`LoopInbox`.

- **Attached** (:meth:`LoopInbox.attach` from the loop's thread): a call from another thread is
  queued; the loop runs every queued call at the top of its next cycle (:meth:`LoopInbox.drain`),
  before it reads the bus, and the caller gets the result then (it waits at most about one
  period). The loop never takes a lock, so a callback on a normal-priority thread can never hold
  the real-time thread up. A call from the loop's own thread (a mode change the supervisor asks
  for within the cycle) runs at once: that is what lets a stage change switch all its joints in
  one cycle.
- **Not attached** (a standalone node whose cycle is an executor timer): a call runs at once under
  :attr:`LoopInbox.lock`, which the node's cycle holds too (:meth:`LoopInbox.guard`).

If the loop stops (or stalls) for longer than ``timeout``, a queued call is withdrawn and
:class:`LoopNotRunning` is raised to the caller, which answers its request with that error:
nothing a withdrawn call would have done happens later.
"""

from __future__ import annotations

import contextlib
import threading
from collections import deque
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")

_NOTHING = contextlib.nullcontext()

#: How long a caller waits for the loop by default, s (hundreds of periods at 250 Hz).
DEFAULT_TIMEOUT = 1.0


class LoopNotRunning(RuntimeError):
    """The control loop did not run a queued call within its timeout."""


class _Call:
    __slots__ = ("args", "done", "error", "fn", "result", "withdrawn")

    def __init__(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
        self.fn = fn
        self.args = args
        self.done = threading.Event()
        self.result: Any = None
        self.error: BaseException | None = None
        self.withdrawn = False


class LoopInbox:
    """The queue between a node's callbacks and the control loop (see the module docstring)."""

    def __init__(self, name: str, timeout: float = DEFAULT_TIMEOUT) -> None:
        self.name = name
        self.timeout = timeout
        #: held by a call and by the node's cycle while the inbox is not attached
        self.lock = threading.RLock()
        self._queue: deque[_Call] = deque()
        self._loop_ident: int | None = None
        self._guard = threading.Lock()  # the queue against withdrawal, never held across a call
        #: calls the loop has run (for diagnostics and tests)
        self.handled = 0

    @property
    def attached(self) -> bool:
        """A loop thread runs the queued calls."""
        return self._loop_ident is not None

    def attach(self) -> None:
        """From the loop's thread, before its first cycle: queue the other threads' calls."""
        self._loop_ident = threading.get_ident()

    def detach(self) -> None:
        """The loop stops: run what is still queued, then calls run at once again (locked)."""
        with self.lock:
            self._loop_ident = None
            self.drain()

    def call(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)`` on the loop (queued) or at once (on the loop's thread, or unattached).

        Raises:
            LoopNotRunning: attached, and the loop did not take the call within ``timeout``.
            Whatever ``fn`` raised.
        """
        loop = self._loop_ident
        if loop is None:
            with self.lock:
                return fn(*args)
        if loop == threading.get_ident():
            return fn(*args)
        item = _Call(fn, args)
        with self._guard:
            self._queue.append(item)
        if not item.done.wait(self.timeout):
            with self._guard:
                if not item.done.is_set():
                    item.withdrawn = True
                    with contextlib.suppress(ValueError):
                        self._queue.remove(item)
            if item.withdrawn:
                raise LoopNotRunning(
                    f"{self.name}: the control loop did not take the request within "
                    f"{self.timeout:g} s (stopped or stalled); nothing was changed"
                )
            item.done.wait()
        if item.error is not None:
            raise item.error
        return item.result  # type: ignore[no-any-return]

    def drain(self) -> int:
        """Run every queued call, in order (the loop's thread, the top of a cycle).

        Returns how many ran. An exception of a call goes to its caller, not to the loop.
        """
        ran = 0
        queue = self._queue
        while queue:
            with self._guard:
                if not queue:
                    break
                item = queue.popleft()
            try:
                item.result = item.fn(*item.args)
            except Exception as exc:  # the caller re-raises it
                item.error = exc
            item.done.set()
            ran += 1
        self.handled += ran
        return ran

    def guard(self) -> contextlib.AbstractContextManager[Any]:
        """Around the node's own cycle: nothing when attached (the loop), else the lock.

        Taken by every driver's read and write of every cycle: no generator-based context
        manager on that path, a shared no-op one or the lock itself.
        """
        return _NOTHING if self._loop_ident is not None else self.lock


def run_to_completion(coroutine: Any, what: str) -> Any:
    """The result of ``coroutine``, which must finish without suspending.

    For a handler whose awaits are all answered within the process (the wrist's ``set_mode``
    on the arm controller's loop, whose motor drivers answer within the call).

    Raises:
        RuntimeError: the coroutine suspended on something that is not in this process.
    """
    try:
        coroutine.send(None)
    except StopIteration as finished:
        return finished.value
    coroutine.close()
    raise RuntimeError(
        f"{what}: the in-process handler waited on something that is not in this process"
    )
