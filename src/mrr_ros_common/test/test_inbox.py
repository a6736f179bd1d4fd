"""LoopInbox: callbacks reach the loop's state through a queue the loop drains."""

from __future__ import annotations

import threading
import time

import pytest
from mrr_ros_common.inbox import LoopInbox, LoopNotRunning, run_to_completion


class _Loop:
    """A loop thread that drains ``inbox`` every ``period`` and records what ran on it."""

    def __init__(self, inbox: LoopInbox, period: float = 0.004) -> None:
        self.inbox = inbox
        self.period = period
        self.cycles = 0
        self.stop = threading.Event()
        self.attached = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        self.inbox.attach()
        self.attached.set()
        try:
            while not self.stop.is_set():
                self.inbox.drain()
                self.cycles += 1
                time.sleep(self.period)
        finally:
            self.inbox.detach()

    def __enter__(self) -> _Loop:
        self.thread.start()
        self.attached.wait(1.0)
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(1.0)


def test_unattached_a_call_runs_at_once_under_the_lock() -> None:
    inbox = LoopInbox("node")
    assert not inbox.attached
    holder = []
    assert inbox.call(lambda: holder.append(inbox.lock._is_owned()) or 7) == 7  # type: ignore[attr-defined]
    assert holder == [True]


def test_attached_a_call_from_another_thread_runs_on_the_loop_thread() -> None:
    inbox = LoopInbox("node")
    with _Loop(inbox) as loop:
        ran_on = inbox.call(threading.get_ident)
        assert ran_on == loop.thread.ident
        assert inbox.handled == 1


def test_a_call_from_the_loop_thread_itself_runs_at_once() -> None:
    inbox = LoopInbox("node")
    inbox.attach()
    try:
        assert inbox.call(lambda: 3) == 3  # no drain needed: the caller is the loop
        assert inbox.handled == 0
    finally:
        inbox.detach()


def test_calls_run_in_order_and_an_error_goes_to_its_caller_not_to_the_loop() -> None:
    inbox = LoopInbox("node")
    order: list[int] = []

    def boom() -> None:
        raise ValueError("bad request")

    with _Loop(inbox) as loop:
        threads = [
            threading.Thread(target=lambda i=i: inbox.call(order.append, i)) for i in range(3)
        ]
        for t in threads:
            t.start()
            t.join()
        with pytest.raises(ValueError, match="bad request"):
            inbox.call(boom)
        cycles = loop.cycles
        inbox.call(order.append, 3)
        assert loop.cycles > cycles  # the loop lives on after the error
    assert order == [0, 1, 2, 3]


def test_a_stopped_loop_withdraws_the_call_and_nothing_runs_later() -> None:
    inbox = LoopInbox("node", timeout=0.05)
    inbox.attach()  # from this thread: a loop that never drains
    ran = []
    caller_error: list[BaseException] = []

    def caller() -> None:
        try:
            inbox.call(ran.append, 1)
        except LoopNotRunning as exc:
            caller_error.append(exc)

    t = threading.Thread(target=caller)
    t.start()
    t.join(1.0)
    assert caller_error and "did not take the request" in str(caller_error[0])
    assert inbox.drain() == 0  # withdrawn: the late loop does not run it
    assert ran == []
    inbox.detach()


def test_detach_runs_what_is_queued_and_calls_then_run_at_once() -> None:
    inbox = LoopInbox("node")
    with _Loop(inbox):
        pass
    assert not inbox.attached
    assert inbox.call(lambda: "direct") == "direct"


def test_run_to_completion_finishes_a_coroutine_that_never_suspends() -> None:
    async def answered() -> int:
        return 5

    class _Pending:
        def __await__(self):  # type: ignore[no-untyped-def]
            yield self

    async def waits() -> None:
        await _Pending()

    assert run_to_completion(answered(), "x") == 5
    with pytest.raises(RuntimeError, match="x: the in-process handler waited"):
        run_to_completion(waits(), "x")
