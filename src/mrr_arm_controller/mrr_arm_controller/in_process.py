"""Same-process stand-ins for the topics and services between the arm controller's nodes.

The supervisor and the wrist node talk to their joints through a command publisher and a
``set_mode`` client. Hosted by the arm controller, those are these objects: a command goes
straight into the driver (or the wrist) on the loop's thread, and a mode change runs the
server's handler within the call, so that every mode change a cycle asks for is in the
drivers' cores before the cycle writes its frames (atomic group switches). No DDS, no
executor wake on this path.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from mrr_ros_common.inbox import run_to_completion
from rclpy.task import Future


class InProcessCommand:
    """A command port whose ``publish_values(setpoint, feedforward)`` calls ``deliver`` at once.

    ``deliver`` is the receiving node's ``command_values`` (a joint driver's or the wrist's):
    no message is built on this path.
    """

    def __init__(self, deliver: Callable[[Any, Any], None]) -> None:
        self._deliver = deliver

    def publish_values(self, setpoint: Any, feedforward: Any) -> None:
        """Hand the command to the receiving node on this thread."""
        self._deliver(setpoint, feedforward)


class InProcessClient:
    """A service client whose server is a handler in the same process.

    ``call_async`` runs ``handler(request, response)`` on the caller's thread and returns a
    future that is already done. A coroutine handler (the wrist's ``set_mode``, whose motors
    are in-process too) must complete without suspending; if it would suspend, the call fails
    with a clear error instead of blocking.
    """

    def __init__(self, srv_type: Any, handler: Callable[..., Any], srv_name: str) -> None:
        self._srv_type = srv_type
        self._handler = handler
        self.srv_name = srv_name

    def service_is_ready(self) -> bool:
        """Always: the server lives in this process."""
        return True

    def call_async(self, request: Any) -> Future:
        """Run the handler now; the returned future holds its response (or its error)."""
        future = Future()
        try:
            result = self._handler(request, self._srv_type.Response())
            if inspect.iscoroutine(result):
                result = run_to_completion(result, self.srv_name)
        except Exception as exc:  # the caller's done-callback reports it
            future.set_exception(exc)
            return future
        future.set_result(result)
        return future
