"""The executor the MRR nodes spin in, and the loop that spins it.

rclpy's ``SingleThreadedExecutor`` rebuilds its wait set in Python on every wake. rclpy (7.1.6
here, Jazzy) also ships the C++ ``rclpy.experimental.EventsExecutor``, which dispatches from
middleware events instead. On a node shaped like the supervisor (six ``ModuleState``
publishers at 250 Hz, one 250 Hz timer, 5 s; a throwaway script) it took 12 % of a core
against 28 % for the single-threaded executor, and the idle supervisor of the full graph went
from 39 % to 21 % (``benchmarks/bench_graph.py``).

It is not the default (``MRR_EXECUTOR=events`` selects it), because of what trying it found:

* while a coroutine is pending (the supervisor's ``open_door`` execute callback awaits its
  task for the whole goal), its ``spin_once()`` returns at once: :func:`spin` became a busy
  loop, and the supervisor took 64-96 % of a core during a goal instead of 40-68 %;
* its ``spin()`` never ran a 250 Hz timer and did not return on shutdown, while ``spin_once()``
  works, hence :func:`spin`'s loop on ``spin_once``;
* it refuses guard conditions (``RuntimeError: Guard conditions not supported``), calls a
  coroutine service handler without awaiting it, and fails on a raw (``raw=True``)
  subscription (``SystemError: null argument to internal routine``): the joint drivers, the
  wrist node and the recorder cannot use it at all.

Timers on sim time, services, clients awaited in coroutines and action servers do work under it.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

#: What rclpy raises when the executor or a callback already under way touches a context that
#: a signal shut down meanwhile ("publisher's context is invalid", "failed to initialize wait
#: set: ... rcl_shutdown() was called").
RCLError = _rclpy.RCLError

#: Environment variable choosing the executor: ``single`` (default) or ``events``.
EXECUTOR_ENV = "MRR_EXECUTOR"
EXECUTOR_KINDS = ("single", "events")


def executor_kind() -> str:
    """The executor chosen by ``MRR_EXECUTOR``; unknown values fall back to ``single``."""
    kind = os.environ.get(EXECUTOR_ENV, "single").strip().lower()
    return kind if kind in EXECUTOR_KINDS else "single"


def make_executor(context: Context | None = None, kind: str | None = None) -> Executor:
    """A new executor of ``kind`` (default: :func:`executor_kind`) for ``context``."""
    kind = kind or executor_kind()
    if kind == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # an rclpy without it: the single-threaded one still works
            return SingleThreadedExecutor(context=context)
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin(executor: Executor, context: Context | None = None, period: float = 0.1) -> None:
    """Spin ``executor`` until ``context`` shuts down (``rclpy.spin`` without its ``spin()``).

    Raises whatever the executor raises on shutdown (``ExternalShutdownException``), as
    ``rclpy.spin`` does, so the nodes' ``main`` keep their handling.
    """
    context = context or rclpy.get_default_context()
    while context.ok():
        executor.spin_once(timeout_sec=period)


@contextmanager
def ignore_shutdown_race(context: Context | None = None) -> Iterator[None]:
    """Around work that publishes: SIGINT shutting ``context`` down meanwhile ends it quietly.

    The work is a callback or a control thread's cycle. That race shows as an ``RCLError``
    with the context no longer ok; an ``RCLError`` while the context is still fine is a real
    error and propagates.
    """
    try:
        yield
    except RCLError:
        if (context or rclpy.get_default_context()).ok():
            raise


@contextmanager
def quiet_shutdown(context: Context | None = None) -> Iterator[None]:
    """Around a node's spin: Ctrl-C and a shutdown from outside end it without a traceback.

    It also covers the race where SIGINT shuts the context down while a timer callback
    publishes or the executor builds its wait set (:func:`ignore_shutdown_race`).
    """
    try:
        with ignore_shutdown_race(context):
            yield
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
