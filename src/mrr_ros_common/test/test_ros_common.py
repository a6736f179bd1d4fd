"""The shared profiles match the pairings the graph relies on; descriptors carry their ranges."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from mrr_ros_common import (
    DIAGNOSTICS_QOS,
    LATEST_BEST_EFFORT,
    LATEST_RELIABLE,
    QUEUED_RELIABLE,
    descriptor,
)


def test_profiles():
    assert LATEST_BEST_EFFORT.reliability is ReliabilityPolicy.BEST_EFFORT
    assert LATEST_BEST_EFFORT.depth == 1
    assert LATEST_RELIABLE.reliability is ReliabilityPolicy.RELIABLE
    assert LATEST_RELIABLE.depth == 1
    assert QUEUED_RELIABLE.reliability is ReliabilityPolicy.RELIABLE
    assert QUEUED_RELIABLE.depth == 10
    assert DIAGNOSTICS_QOS.reliability is ReliabilityPolicy.RELIABLE
    assert DIAGNOSTICS_QOS.durability is DurabilityPolicy.VOLATILE


def test_descriptor_ranges():
    d = descriptor("rate, Hz", read_only=True, float_range=(1.0, 1000.0))
    assert d.read_only and d.description == "rate, Hz"
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (
        1.0,
        1000.0,
    )
    assert not d.integer_range
    i = descriptor("node id", int_range=(1, 127))
    assert (
        i.integer_range[0].from_value,
        i.integer_range[0].to_value,
        i.integer_range[0].step,
    ) == (
        1,
        127,
        1,
    )
    assert not i.read_only and not i.floating_point_range
