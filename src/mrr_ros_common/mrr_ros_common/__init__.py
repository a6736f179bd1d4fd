"""What the MRR nodes share on the ROS side: QoS profiles and parameter descriptors.

The profiles are chosen so that every pairing the graph uses matches: a best-effort
subscription accepts reliable and best-effort publishers, and a reliable publisher reaches
reliable and best-effort subscribers. Each node names them after their role
(``STATE_QOS = LATEST_BEST_EFFORT``...) and says why that role takes that profile.
"""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: High-rate streams where only the newest sample matters (states, setpoints, truth).
LATEST_BEST_EFFORT = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT
)
#: Newest sample, delivered reliably: reaches reliable and best-effort subscribers alike.
LATEST_RELIABLE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE
)
#: Messages that must each arrive (commands to a reliable subscriber), with a short queue.
QUEUED_RELIABLE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
)
#: The newest sample, kept for subscribers that come later ("latched", like ROS 1's latch):
#: a value that changes only while a task runs and must still be readable afterwards.
LATCHED_RELIABLE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: /diagnostics, as diagnostic aggregators expect it: reliable, volatile.
DIAGNOSTICS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


def descriptor(
    description: str,
    *,
    read_only: bool = False,
    float_range: tuple[float, float] | None = None,
    int_range: tuple[int, int] | None = None,
) -> ParameterDescriptor:
    """A parameter descriptor with an optional closed range (``ros2 param describe`` shows it)."""
    d = ParameterDescriptor(description=description, read_only=read_only)
    if float_range is not None:
        d.floating_point_range = [
            FloatingPointRange(from_value=float_range[0], to_value=float_range[1], step=0.0)
        ]
    if int_range is not None:
        d.integer_range = [IntegerRange(from_value=int_range[0], to_value=int_range[1], step=1)]
    return d
