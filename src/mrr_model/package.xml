<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mrr_model</name>
  <version>0.1.0</version>
  <description>Pure model of the MRR joint modules (no ROS): the friction model and the module table, read from the robot description.</description>
  <maintainer email="mrr-dev@example.com">MRR developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>mrr_description</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
