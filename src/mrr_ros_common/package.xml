<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mrr_ros_common</name>
  <version>0.1.0</version>
  <description>What the MRR nodes share on the ROS side: their QoS profiles and parameter descriptors.</description>
  <maintainer email="mrr-dev@example.com">MRR developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>mrr_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <exec_depend>rosgraph_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>std_srvs</test_depend>

  <test_depend>builtin_interfaces</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
