"""Two-process self-test of the ROS environment: topics and services with ``mrr_msgs`` types.

``selftest_peer server`` publishes ``mrr_msgs/ModuleState`` on ``/mrr/selftest/state`` and
serves ``mrr_msgs/srv/SetMode`` on ``/mrr/selftest/set_mode``; it exits after a successful
``SetMode`` call or after ``--timeout`` seconds. ``selftest_peer client`` waits for one state
message, calls ``set_mode`` with ``MODE_TORQUE``, and exits 0 only if both worked. ``mrr selftest``
runs the pair; a user runs it to check that DDS works on their machine (domain, localhost-only
discovery) before starting the arm.
"""

from __future__ import annotations

import argparse
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

from mrr_msgs.msg import ModuleState
from mrr_msgs.srv import SetMode

STATE_TOPIC = "/mrr/selftest/state"
SERVICE = "/mrr/selftest/set_mode"
# Reliable + transient-local, so the client gets a state even if it subscribes late.
LATCHED_QOS = QoSProfile(
    depth=1,
    reliability=QoSReliabilityPolicy.RELIABLE,
    durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
)


class SelftestServer(Node):
    """Publishes a state at 10 Hz and accepts one SetMode call."""

    def __init__(self) -> None:
        super().__init__("selftest_server")
        self.mode = ModuleState.MODE_OFF
        self.done = False
        self._pub = self.create_publisher(ModuleState, STATE_TOPIC, LATCHED_QOS)
        self._srv = self.create_service(SetMode, SERVICE, self._on_set_mode)
        self._timer = self.create_timer(0.1, self._publish)

    def _publish(self) -> None:
        msg = ModuleState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.module = "selftest"
        msg.mode = self.mode
        msg.position = 0.25
        self._pub.publish(msg)

    def _on_set_mode(
        self, request: SetMode.Request, response: SetMode.Response
    ) -> SetMode.Response:
        known = {
            SetMode.Request.MODE_OFF,
            SetMode.Request.MODE_POSITION,
            SetMode.Request.MODE_TORQUE,
            SetMode.Request.MODE_PASSIVE,
        }
        if request.mode not in known:
            response.success = False
            response.message = f"unknown mode {request.mode}"
            return response
        self.mode = request.mode
        response.success = True
        response.message = f"mode set to {request.mode}"
        self.done = True
        return response


class SelftestClient(Node):
    """Waits for a state, then calls SetMode(MODE_TORQUE) asynchronously."""

    def __init__(self) -> None:
        super().__init__("selftest_client")
        self.state: ModuleState | None = None
        self.result: SetMode.Response | None = None
        self._sub = self.create_subscription(ModuleState, STATE_TOPIC, self._on_state, LATCHED_QOS)
        self._client = self.create_client(SetMode, SERVICE)
        self._future = None

    def _on_state(self, msg: ModuleState) -> None:
        self.state = msg
        if self._future is None and self._client.service_is_ready():
            request = SetMode.Request(mode=SetMode.Request.MODE_TORQUE)
            self._future = self._client.call_async(request)
            self._future.add_done_callback(self._on_reply)

    def _on_reply(self, future) -> None:
        self.result = future.result()


def main(args: list[str] | None = None) -> int:
    """Run one side of the self-test; returns 0 on success."""
    argv = rclpy.utilities.remove_ros_args(args if args is not None else sys.argv)[1:]
    parser = argparse.ArgumentParser(prog="selftest_peer", description=__doc__.splitlines()[0])
    parser.add_argument("role", choices=("server", "client"))
    parser.add_argument("--timeout", type=float, default=20.0, help="give up after this many s")
    options = parser.parse_args(argv)
    rclpy.init(args=args)
    node = SelftestServer() if options.role == "server" else SelftestClient()
    deadline = node.get_clock().now().nanoseconds + int(options.timeout * 1e9)
    ok = False
    try:
        while rclpy.ok() and node.get_clock().now().nanoseconds < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if isinstance(node, SelftestServer) and node.done:
                # Serve a little longer so the reply reaches the client.
                for _ in range(10):
                    rclpy.spin_once(node, timeout_sec=0.05)
                ok = True
                break
            if isinstance(node, SelftestClient) and node.result is not None:
                ok = node.result.success and node.state is not None
                print(
                    f"selftest client: state from '{node.state.module}', "
                    f"set_mode -> {node.result.message}"
                )
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if not ok:
        print(
            f"selftest {options.role}: no peer answered within {options.timeout:.0f} s",
            file=sys.stderr,
        )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
