"""One rclpy node per MRR joint module, bridging CAN to ROS topics and services."""
