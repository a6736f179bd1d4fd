"""The shared profiles match the pairings the graph relies on; descriptors carry their ranges."""

from __future__ import annotations

import pytest
from mrr_ros_common.background import BackgroundNode
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from std_srvs.srv import Trigger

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


def test_background_node_calls_a_service_and_times_out_on_a_missing_one():
    server, client = BackgroundNode("bg_server"), BackgroundNode("bg_client")
    try:

        def answer(request, response):
            response.success, response.message = True, "pong"
            return response

        server.node.create_service(Trigger, "/bg_test/ping", answer)
        response = client.call(Trigger, "/bg_test/ping", Trigger.Request(), timeout=10.0)
        assert response.success and response.message == "pong"
        with pytest.raises(TimeoutError, match="/bg_test/absent not available"):
            client.call(Trigger, "/bg_test/absent", Trigger.Request(), timeout=0.2)
    finally:
        client.close()
        server.close()
