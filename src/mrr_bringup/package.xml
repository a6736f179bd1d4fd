<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mrr_bringup</name>
  <version>0.1.0</version>
  <description>The mrr command-line tool, graph bring-up, and experiment recording.</description>
  <maintainer email="mrr-dev@example.com">MRR developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>mrr_ros_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>mrr_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>mrr_description</exec_depend>
  <exec_depend>mrr_joint_driver</exec_depend>
  <exec_depend>mrr_sim</exec_depend>
  <exec_depend>mrr_model</exec_depend>
  <exec_depend>mrr_protocol</exec_depend>
  <exec_depend>mrr_experiments</exec_depend>
  <exec_depend>mrr_supervisor</exec_depend>
  <exec_depend>mrr_wrist</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-pybullet-pip</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <exec_depend>python3-rich</exec_depend>
  <!-- pip: mcap (the MCAP library itself has no rosdep key; requirements/lock.txt pins it) -->
  <!-- pip: foxglove-sdk (the live view's WebSocket server and schemas) -->
  <!-- pip: mcap-protobuf-support (decodes the bags' foxglove.FrameTransforms channels) -->
  <!-- pip: protobuf (google.protobuf, the transforms' encoding) -->
  <!-- pip: imageio (the run's video; its ffmpeg comes from the imageio-ffmpeg wheel) -->
  <!-- pip: lz4 (MCAP chunk compression) -->
  <!-- pip: zstandard (MCAP chunk compression) -->
  <!-- pip: websockets (the Foxglove protocol client of the view's tests) -->
  <exec_depend>mrr_arm_controller</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-msgpack</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
