"""The ``main()`` of a node that needs nothing but rclpy's executor: the Jazzy pattern, once.

``rclpy.init``; build the node, where a configuration error is one line on stdout and exit
code 2 (no traceback for a user); spin until SIGINT/SIGTERM; destroy the node and shut down.
"""

from __future__ import annotations

from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def spin_node(
    factory: Callable[[], Node],
    label: str,
    errors: type[Exception] | tuple[type[Exception], ...],
    *,
    args: list[str] | None = None,
    close: Callable[[Node], None] | None = None,
) -> None:
    """Run the node ``factory`` builds until SIGINT/SIGTERM.

    Args:
        factory: builds the node (after ``rclpy.init``).
        label: the prefix of the one-line error, e.g. the executable's name.
        errors: what ``factory`` raises for a bad configuration: reported, exit code 2.
        args: the command-line arguments for ``rclpy.init``.
        close: called with the node before it is destroyed (threads, servers of its own).

    Raises:
        SystemExit: code 2 when ``factory`` raised one of ``errors``.
    """
    rclpy.init(args=args)
    try:
        node = factory()
    except errors as exc:
        print(f"{label}: {exc}", flush=True)
        rclpy.try_shutdown()
        raise SystemExit(2) from None
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if close is not None:
            close(node)
        node.destroy_node()
        rclpy.try_shutdown()
