"""Watching joint-driver nodes from outside: their ``~/state`` and their ``/diagnostics``."""

from __future__ import annotations

import time
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy

from mrr_msgs.msg import ModuleState
from mrr_ros_common.background import BackgroundNode


class ModuleWatch(BackgroundNode):
    """Every ``/mrr/<module>/state`` of ``modules`` and every ``/diagnostics`` array, kept.

    Args:
        modules: module names (driver nodes ``/mrr/<module>``).
        name: this node's name.
        timeout: default of :meth:`wait_for`, s.
    """

    def __init__(self, modules: list[str], name: str = "module_watch", timeout: float = 20.0):
        super().__init__(name)
        self.timeout = timeout
        self.states: dict[str, list[ModuleState]] = {m: [] for m in modules}
        self.diagnostics: list[DiagnosticArray] = []
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
        for module in modules:
            self.node.create_subscription(
                ModuleState, f"/mrr/{module}/state", self.states[module].append, qos
            )
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 50)

    def wait_for(
        self,
        module: str,
        predicate: Callable[[ModuleState], object],
        timeout: float | None = None,
    ) -> ModuleState:
        """The first latest state of ``module`` that satisfies ``predicate``.

        Raises:
            AssertionError: none did within ``timeout`` s (default: the watch's).
        """
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        while time.monotonic() < deadline:
            states = self.states[module]
            if states and predicate(states[-1]):
                return states[-1]
            time.sleep(0.01)
        raise AssertionError(f"{module}: condition not met; last state {self.states[module][-1:]}")

    def diagnostic_values(self, module: str) -> dict[str, str]:
        """Key/values of the newest diagnostics status of ``module``'s driver.

        Raises:
            AssertionError: none has arrived.
        """
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == f"mrr/{module}: joint driver":
                    return {kv.key: kv.value for kv in status.values}
        raise AssertionError(f"no diagnostics from {module}")
