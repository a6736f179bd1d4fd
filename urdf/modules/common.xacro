<?xml version="1.0"?>
<!-- Shared pieces of the MRR module macros: materials and the inertia of simple solids.
     Units are SI (m, kg, kg*m^2). A solid's own z axis is its symmetry axis. -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">

  <xacro:macro name="mrr_materials" params="">
    <material name="mrr_blue"><color rgba="0.20 0.35 0.75 1.0"/></material>
    <material name="mrr_grey"><color rgba="0.60 0.62 0.65 1.0"/></material>
    <material name="mrr_dark"><color rgba="0.15 0.15 0.17 1.0"/></material>
    <material name="mrr_yellow"><color rgba="0.95 0.80 0.15 1.0"/></material>
  </xacro:macro>

  <!-- Solid cylinder of mass m, radius r, length h about its centre, axis along local z. -->
  <xacro:macro name="cylinder_inertial" params="m r h xyz rpy">
    <inertial>
      <origin xyz="${xyz}" rpy="${rpy}"/>
      <mass value="${m}"/>
      <inertia ixx="${m * (3.0 * r * r + h * h) / 12.0}" ixy="0" ixz="0"
               iyy="${m * (3.0 * r * r + h * h) / 12.0}" iyz="0"
               izz="${0.5 * m * r * r}"/>
    </inertial>
  </xacro:macro>

  <!-- Solid sphere of mass m and radius r about its centre. -->
  <xacro:macro name="sphere_inertial" params="m r xyz">
    <inertial>
      <origin xyz="${xyz}" rpy="0 0 0"/>
      <mass value="${m}"/>
      <inertia ixx="${0.4 * m * r * r}" ixy="0" ixz="0"
               iyy="${0.4 * m * r * r}" iyz="0" izz="${0.4 * m * r * r}"/>
    </inertial>
  </xacro:macro>

  <!-- Solid box of mass m and edges (a, b, c) along local (x, y, z), about its centre. -->
  <xacro:macro name="box_inertial" params="m a b c xyz">
    <inertial>
      <origin xyz="${xyz}" rpy="0 0 0"/>
      <mass value="${m}"/>
      <inertia ixx="${m * (b * b + c * c) / 12.0}" ixy="0" ixz="0"
               iyy="${m * (a * a + c * c) / 12.0}" iyz="0"
               izz="${m * (a * a + b * b) / 12.0}"/>
    </inertial>
  </xacro:macro>

  <!-- A massless frame rigidly attached to `parent` (e.g. wrist_center, tool). -->
  <xacro:macro name="mrr_frame" params="name parent xyz">
    <joint name="${name}_joint" type="fixed">
      <parent link="${parent}"/>
      <child link="${name}"/>
      <origin xyz="${xyz}" rpy="0 0 0"/>
    </joint>
    <link name="${name}">
      <inertial>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <mass value="0"/>
        <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
      </inertial>
    </link>
  </xacro:macro>
</robot>
