<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mrr_experiments</name>
  <version>0.1.0</version>
  <description>Experiments and shared test benches (no ROS): a joint driver against the emulated module firmware and plant on simulated time; friction identification runs.</description>
  <maintainer email="mrr-dev@example.com">MRR developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>mrr_model</exec_depend>
  <exec_depend>mrr_protocol</exec_depend>
  <exec_depend>mrr_joint_driver</exec_depend>
  <exec_depend>mrr_sim</exec_depend>
  <exec_depend>mrr_supervisor</exec_depend>
  <exec_depend>mrr_wrist</exec_depend>
  <exec_depend>mrr_description</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
