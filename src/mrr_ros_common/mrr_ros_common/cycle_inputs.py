"""Subscriptions that a control cycle reads itself, instead of an executor dispatching them.

rclpy's single-threaded executor rebuilds its wait set in Python for every message it
dispatches: at the graph's rates (six drivers' commands at 250 Hz in one process) that overhead
costs more than the callbacks. A cycle that runs anyway (a driver's control thread, the wrist
node's timer, the recorder's drain timer) can take its inputs itself, as ros2_control's
controllers read their command buffers in ``update()``.

:class:`CycleInputs` creates its subscriptions on the owner node (so ``ros2 node info`` lists
them as usual) in a callback group whose ``can_execute`` is always false: rclpy's executor
leaves such entities out of its wait set. :meth:`CycleInputs.take` takes every queued message of
every subscription, oldest first, with ``take_message`` (what the executor itself calls), and
hands each to its callback on the calling thread. The subscriptions' history depth bounds what
can wait between two takes. For nodes spun by rclpy's Python executors (the C++ events executor
does not consult callback groups this way).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node
from rclpy.qos import QoSProfile


def received_monotonic(info: dict) -> float:
    """When the middleware received a message (its ``received_timestamp``), on time.monotonic().

    For callbacks subscribed ``with_info``: a message taken at the start of a cycle was
    received earlier, and latencies and ages start from the reception. Without a stamp, now.
    """
    stamp = info.get("received_timestamp") or 0
    now = time.monotonic()
    if not stamp:
        return now
    return now - max(0.0, time.time() - stamp * 1e-9)


class _TakenByTheCycle(CallbackGroup):
    """A callback group no executor ever runs: its entities are read by :meth:`CycleInputs.take`."""

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        return None


class CycleInputs:
    """Subscriptions of ``owner`` read by :meth:`take` (see the module docstring)."""

    def __init__(self, owner: Node) -> None:
        self._owner = owner
        self._group = _TakenByTheCycle()
        self._entries: list[tuple[Any, Callable[..., None], bool]] = []

    def subscribe(
        self,
        msg_type: Any,
        topic: str,
        callback: Callable[..., None],
        qos: QoSProfile,
        *,
        raw: bool = False,
        with_info: bool = False,
    ) -> Any:
        """Subscribe ``owner`` to ``topic``, for :meth:`take`; returns the subscription.

        ``callback(msg)``, or ``callback(msg, info)`` with ``with_info`` (``info`` is the
        middleware's message info: ``source_timestamp``, ``received_timestamp``...). With
        ``raw`` the message is its serialized CDR bytes.
        """
        subscription = self._owner.create_subscription(
            msg_type, topic, callback, qos, callback_group=self._group, raw=raw
        )
        self._entries.append((subscription, callback, with_info))
        return subscription

    def unsubscribe(self, subscription: Any) -> None:
        """Stop taking from ``subscription`` and destroy it."""
        self._entries = [e for e in self._entries if e[0] is not subscription]
        self._owner.destroy_subscription(subscription)

    def take(self) -> int:
        """Take every queued message and call its callback; returns how many were taken."""
        count = 0
        for subscription, callback, with_info in self._entries:
            handle = subscription.handle
            msg_type = subscription.msg_type
            raw = subscription.raw
            while True:
                with handle:
                    taken = handle.take_message(msg_type, raw)
                if taken is None:
                    break
                count += 1
                if with_info:
                    callback(taken[0], taken[1])
                else:
                    callback(taken[0])
        return count

    def destroy(self) -> None:
        """Destroy the subscriptions (before the owner node goes)."""
        for subscription, _, _ in self._entries:
            self._owner.destroy_subscription(subscription)
        self._entries = []
