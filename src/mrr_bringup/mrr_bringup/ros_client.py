"""The ROS side of the ``mrr`` commands: one short-lived node, services, discovery.

A command makes one :class:`CliNode` (its own rclpy context, spun on a background thread, as
the graph tests' watchers are), finds the module it was given among those running, and calls
its services. Unknown names fail fast, listing the modules that run.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from typing import Any

from mrr_bringup.exceptions import MrrError
from mrr_bringup.node_names import NAMESPACE, UnknownModule, modules_offering, node_path

#: How long discovery may take before a name missing from the graph counts as unknown, s.
DISCOVERY_GRACE = 1.5


def _node_gone() -> type[Exception]:
    from rclpy.node import NodeNameNonExistentError

    return NodeNameNonExistentError


class CliNode:
    """A node of the ``mrr`` tool in a context of its own; a context manager."""

    def __init__(self, name: str = "mrr_cli") -> None:
        from mrr_ros_common.background import BackgroundNode

        # Ctrl-C is Python's KeyboardInterrupt in the command's own thread, handled there
        self._background = BackgroundNode(name, ros_signal_handlers=False)
        self.node = self._background.node
        self.executor = self._background.executor

    def __enter__(self) -> CliNode:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        """Destroy the node and shut its context down (a second Ctrl-C meanwhile is ignored)."""
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            self._background.close()
        finally:
            signal.signal(signal.SIGINT, previous)

    def running_modules(self, service: str = "set_mode") -> list[str]:
        """Names of the nodes under /mrr that serve ``~/<service>`` (drivers, the wrist node)."""
        servers = []
        for name, namespace in self.node.get_node_names_and_namespaces():
            if namespace != NAMESPACE:
                continue
            try:
                services = self.node.get_service_names_and_types_by_node(name, namespace)
            except _node_gone():  # it left between the two calls
                continue
            servers.append((name, [s for s, _types in services]))
        return modules_offering(servers, service)

    def module_client(self, module: str, service: str, srv_type: Any, timeout: float) -> Any:
        """A ready client of ``/mrr/<module>/<service>``.

        Raises:
            UnknownModule: after discovery, no such module runs (the message lists those that do).
            MrrError: the module runs but its service did not come up within ``timeout`` s.
        """
        name = f"{node_path(module)}/{service}"
        client = self.node.create_client(srv_type, name)
        start = time.monotonic()
        while time.monotonic() - start < timeout:
            if client.service_is_ready():
                return client
            if time.monotonic() - start > min(DISCOVERY_GRACE, timeout / 2):
                running = self.running_modules(service)
                if running and module not in running:
                    raise UnknownModule(module, "is not running", running)
            time.sleep(0.05)
        running = self.running_modules(service)
        if module not in running:
            raise UnknownModule(module, f"offers no {name} (is its driver running?)", running)
        raise MrrError(f"service {name} is not available within {timeout:.1f} s")

    def call(self, client: Any, request: Any, timeout: float) -> Any:
        """Call a ready client once; the reply.

        Raises:
            MrrError: no reply within ``timeout`` s.
        """
        future = client.call_async(request)
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        if not future.done():
            raise MrrError(f"{client.srv_name} did not answer within {timeout:.1f} s")
        return future.result()

    def call_module(
        self, module: str, service: str, srv_type: Any, request: Any, timeout: float
    ) -> Any:
        """Call ``/mrr/<module>/<service>`` once; the reply (errors as :meth:`module_client`)."""
        client = self.module_client(module, service, srv_type, timeout)
        return self.call(client, request, timeout)

    def in_executor(self, fn: Callable[[], Any]) -> Any:
        """Run ``fn`` on the spinning thread; an rclpy Future of its return value.

        rclpy's ActionClient registers a goal or result request only after sending it: called
        from another thread, a reply the spinning thread handles in between is dropped.
        """
        from rclpy.task import Future

        out = Future()
        self.executor.create_task(lambda: out.set_result(fn()))
        return out

    def wait_future(self, outer: Any, timeout: float, what: str, inner: bool = True) -> Any:
        """Wait for :meth:`in_executor`'s future; with ``inner``, also for the future it holds.

        Raises:
            MrrError: not done within ``timeout`` s.
        """
        deadline = time.monotonic() + timeout

        def wait(future: Any) -> Any:
            while not future.done():
                if time.monotonic() > deadline:
                    raise MrrError(f"timed out after {timeout:.0f} s waiting for {what}")
                time.sleep(0.02)
            return future.result()

        value = wait(outer)
        return wait(value) if inner else value

    def wait_for_publishers(self, topics: list[str], timeout: float) -> list[str]:
        """Wait until every topic has a publisher or ``timeout`` s pass; the topics that have."""
        deadline = time.monotonic() + timeout
        while True:
            found = [t for t in topics if self.node.count_publishers(t) > 0]
            if len(found) == len(topics) or time.monotonic() > deadline:
                return found
            time.sleep(0.05)
