<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mrr_arm_controller</name>
  <version>0.1.0</version>
  <description>The arm controller: one process and one real-time loop (read the bus, update the wrist mapping and the door task's force law, write the bus) hosting the joint-driver, wrist and supervisor nodes.</description>
  <maintainer email="mrr-dev@example.com">MRR developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>mrr_msgs</exec_depend>
  <exec_depend>mrr_ros_common</exec_depend>
  <exec_depend>mrr_joint_driver</exec_depend>
  <exec_depend>mrr_wrist</exec_depend>
  <exec_depend>mrr_supervisor</exec_depend>
  <exec_depend>mrr_description</exec_depend>
  <exec_depend>mrr_model</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
