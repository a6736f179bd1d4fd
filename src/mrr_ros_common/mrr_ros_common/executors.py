"""The executor the MRR nodes spin in, and the loop that spins it.

rclpy's ``SingleThreadedExecutor`` rebuilds its wait set in Python on every wake. A node with
six 250 Hz state subscriptions and a 250 Hz timer (the supervisor) wakes about 1,750 times a
second, and that rebuild is most of its CPU. rclpy (7.1.6 here, Jazzy) ships the C++
``rclpy.experimental.EventsExecutor``, which dispatches from middleware events instead. On a
node of that shape, measured here with a throwaway script (six ``ModuleState`` publishers at
250 Hz, one 250 Hz timer, 5 s): 28 % of a core with the single-threaded executor, 12 % with the
events executor.

Caveats of that executor in this rclpy, found by trying it:

* its ``spin()`` never ran a 250 Hz timer and did not return on shutdown, while ``spin_once()``
  works; :func:`spin` therefore loops on ``spin_once``;
* it refuses guard conditions (``RuntimeError: Guard conditions not supported``) and calls a
  coroutine service handler without awaiting it. The joint drivers (their request services
  await the control thread) and the wrist node (its ``set_mode`` awaits both modules) use both,
  so they stay on the single-threaded executor;
* a raw (``raw=True``) subscription fails in it (``SystemError: null argument to internal
  routine``), so the recorder stays on the single-threaded executor too. The supervisor (an
  action server, whose execute coroutine it does run, and asynchronous clients) uses this one;
* it is experimental. ``MRR_EXECUTOR=single`` in the environment selects the single-threaded
  executor wherever the events one would be used, without a rebuild.

Timers on sim time, services, clients awaited in coroutines and action servers work under it.
"""

from __future__ import annotations

import os

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor

#: Environment variable choosing the executor: ``events`` (default) or ``single``.
EXECUTOR_ENV = "MRR_EXECUTOR"
EXECUTOR_KINDS = ("events", "single")


def executor_kind() -> str:
    """The executor chosen by ``MRR_EXECUTOR``; unknown values fall back to ``events``."""
    kind = os.environ.get(EXECUTOR_ENV, "events").strip().lower()
    return kind if kind in EXECUTOR_KINDS else "events"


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


def spin_nodes(*nodes: rclpy.node.Node, context: Context | None = None) -> None:
    """``rclpy.spin`` for ``nodes`` in a new :func:`make_executor` executor, shut down after."""
    executor = make_executor(context)
    for node in nodes:
        executor.add_node(node)
    try:
        spin(executor, context)
    finally:
        executor.shutdown(timeout_sec=1.0)
