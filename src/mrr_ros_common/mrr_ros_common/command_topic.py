"""A command topic fed with values: the standalone side of a same-process command port.

The wrist node and the supervisor send their joints' commands through ``publish_values``.
Standalone that is this: one command message per call, stamped now, on the topic. Hosted by the
arm controller it is a same-process call into the receiving node
(``mrr_arm_controller.in_process.InProcessCommand``), with no message at all.
"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node


class CommandTopic:
    """``publish_values(setpoint, feedforward)`` as one ``msg_type`` message on ``publisher``.

    ``msg_type`` has ``header``, ``setpoint`` and ``feedforward_torque`` (ModuleCommand: floats;
    WristCommand: one value per joint).
    """

    def __init__(self, node: Node, publisher: Any, msg_type: Any) -> None:
        self._node = node
        self._publisher = publisher
        self._msg_type = msg_type

    def publish_values(self, setpoint: Any, feedforward: Any) -> None:
        """Publish one command, stamped now."""
        msg = self._msg_type()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.setpoint = setpoint
        msg.feedforward_torque = feedforward
        self._publisher.publish(msg)
