"""An rclpy node that watches a graph from outside it: for tests, benchmarks and tools.

The node lives in an rclpy context of its own (so it never shares an executor or a shutdown with
the code under test), and a background thread spins it. Service calls wait on the calling thread.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, ShutdownException, SingleThreadedExecutor


class BackgroundNode:
    """A node named ``name`` in its own context, spun by a daemon thread until :meth:`close`."""

    def __init__(self, name: str, *, ros_signal_handlers: bool = True) -> None:
        """Create and start spinning.

        With ``ros_signal_handlers=False`` rclpy installs no SIGINT/SIGTERM handler of its own
        (for a command-line tool): Ctrl-C is then Python's KeyboardInterrupt in the main
        thread, which closes this node in order, instead of rclpy shutting the context down
        under the spinning thread.
        """
        from rclpy.signals import SignalHandlerOptions

        self.context = rclpy.context.Context()
        rclpy.init(
            context=self.context,
            signal_handler_options=None if ros_signal_handlers else SignalHandlerOptions.NO,
        )
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stopping = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stopping and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except (ExternalShutdownException, ShutdownException):
                return

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 10.0) -> Any:
        """Call service ``name`` and return its response.

        Raises:
            TimeoutError: the service did not appear, or did not answer, within ``timeout`` s.
        """
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise TimeoutError(f"{name} not available")
            future = client.call_async(request)
            deadline = time.monotonic() + timeout
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.01)
            if not future.done():
                raise TimeoutError(f"{name} did not answer within {timeout} s")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        """Stop spinning, destroy the node and shut its context down."""
        self._stopping = True
        self._thread.join(timeout=2.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
