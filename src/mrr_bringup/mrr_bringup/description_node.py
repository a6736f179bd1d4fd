"""``/robot_description`` for the bring-up, as ``robot_state_publisher`` offers it on full ROS.

Publishes the URDF of an arm assembly (``mrr_description``, parameter ``assembly``) once on
``/robot_description`` (std_msgs/String), reliable and transient-local, so that every late
subscriber (the recorder, a viewer) gets it. The transforms of the links, which
``robot_state_publisher`` would put on ``/tf``, come from the view (:mod:`mrr_bringup.view_node`)
and into the bags (:mod:`mrr_bringup.bag_frames`) as foxglove.FrameTransforms: ``tf2_msgs``
has no wheel here. On a full ROS install, ``robot_state_publisher`` can run beside this node on
the same description: the topic and its QoS are the ones it uses.
"""

from __future__ import annotations

import mrr_description
from mrr_ros_common.node_main import spin_node
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from std_msgs.msg import String

from mrr_ros_common import LATCHED_RELIABLE

#: robot_state_publisher's QoS for /robot_description.
DESCRIPTION_QOS = LATCHED_RELIABLE


class DescriptionNode(Node):
    """Publishes the assembly's URDF, latched."""

    def __init__(self) -> None:
        super().__init__("robot_description")
        assembly = self.declare_parameter(
            "assembly",
            mrr_description.DEFAULT_ASSEMBLY,
            ParameterDescriptor(description="mrr_description assembly name", read_only=True),
        ).value
        self.urdf = mrr_description.get_assembly(assembly).urdf()
        self.publisher = self.create_publisher(String, "/robot_description", DESCRIPTION_QOS)
        self.publisher.publish(String(data=self.urdf))
        self.get_logger().info(f"/robot_description: '{assembly}' ({len(self.urdf)} bytes)")


def main(args: list[str] | None = None) -> None:
    """Publish until SIGINT/SIGTERM."""
    spin_node(DescriptionNode, "robot_description", mrr_description.DescriptionError, args=args)


if __name__ == "__main__":
    main()
