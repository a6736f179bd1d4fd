<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mrr_supervisor</name>
  <version>0.1.0</version>
  <description>Supervisor: Pinocchio task-space force control and the door-opening task.</description>
  <maintainer email="mrr-dev@example.com">MRR developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>mrr_msgs</exec_depend>
  <exec_depend>mrr_ros_common</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>mrr_description</exec_depend>
  <exec_depend>mrr_protocol</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <test_depend>mrr_wrist</test_depend>
  <!-- benchmarks/knob_force_study.py: the sim scene -->
  <test_depend>mrr_sim</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
