"""Module names on the command line: ``shoulder``, ``/mrr/shoulder`` and ``mrr/shoulder`` alike.

Every command that takes a module (``mode``, ``home``, ``clear-fault``, ``brake``, ``state``)
resolves it here. Pure: no rclpy; the running modules are passed in by the caller.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from mrr_bringup.exceptions import MrrError

#: The namespace of every module driver and of the wrist node.
NAMESPACE = "/mrr"
#: A ROS name token: a letter or underscore, then letters, digits, underscores.
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class UnknownModule(MrrError):
    """A module name that is malformed or names no running module; lists those that run."""

    def __init__(self, text: str, reason: str, running: Iterable[str] | None = None) -> None:
        self.text = text
        self.running = None if running is None else sorted(running)
        message = f"module '{text}' {reason}"
        if self.running is not None:
            listing = ", ".join(self.running) or "none (is `./mrr bringup` running?)"
            message += f"; running modules: {listing}"
        super().__init__(message)


def module_name(text: str) -> str:
    """The bare module name of ``text``: ``shoulder``, ``/mrr/shoulder``, ``mrr/shoulder`` alike.

    Raises:
        UnknownModule: ``text`` is not a module name under ``/mrr`` (another namespace, a
            topic or service path, or not a ROS name).
    """
    parts = [p for p in text.strip().split("/") if p]
    if len(parts) == 2 and parts[0] == NAMESPACE.strip("/"):
        parts = parts[1:]
    if len(parts) != 1 or not _TOKEN.fullmatch(parts[0]):
        raise UnknownModule(
            text, f"is not a module node name (expected e.g. shoulder or {NAMESPACE}/shoulder)"
        )
    return parts[0]


def node_path(name: str) -> str:
    """The fully qualified node name of module ``name`` (already resolved): ``/mrr/<name>``."""
    return f"{NAMESPACE}/{name}"


def modules_offering(servers: Iterable[tuple[str, Iterable[str]]], service: str) -> list[str]:
    """The module names among ``servers`` that serve ``~/<service>``.

    Args:
        servers: (node name, the service names it serves) of each node in :data:`NAMESPACE`;
            a node that only calls a service (a client) does not serve it.
        service: the service's name relative to the node, e.g. ``set_mode``.
    """
    found = set()
    for node, services in servers:
        if _TOKEN.fullmatch(node) and f"{node_path(node)}/{service}" in set(services):
            found.add(node)
    return sorted(found)
