<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mrr_protocol</name>
  <version>0.1.0</version>
  <description>CAN protocol of the MRR joint modules: the DBC spec and its cantools codec (no ROS).</description>
  <maintainer email="mrr-dev@example.com">MRR developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-cantools-pip</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-msgpack</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- benchmarks/bench_bus_rate.py: the thesis arm's module table, and with (simulate) the
       driver core against the emulated firmware; both depend on this package -->
  <test_depend>mrr_model</test_depend>
  <!-- cycle: mrr_joint_driver -->
  <!-- cycle: mrr_sim -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
