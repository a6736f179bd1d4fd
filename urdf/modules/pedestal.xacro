<?xml version="1.0"?>
<!-- A fixed base support (Fig. 2-6): a column of `height` on `parent`; the next module mounts on
     its top, on the column axis. -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:macro name="pedestal" params="name parent height radius mass">
    <joint name="${name}_joint" type="fixed">
      <parent link="${parent}"/>
      <child link="${name}"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
    </joint>
    <link name="${name}">
      <xacro:cylinder_inertial m="${mass}" r="${radius}" h="${height}" xyz="0 0 ${0.5 * height}"
                               rpy="0 0 0"/>
      <visual>
        <origin xyz="0 0 ${0.5 * height}" rpy="0 0 0"/>
        <geometry><cylinder radius="${radius}" length="${height}"/></geometry>
        <material name="mrr_dark"/>
      </visual>
      <collision>
        <origin xyz="0 0 ${0.5 * height}" rpy="0 0 0"/>
        <geometry><cylinder radius="${radius}" length="${height}"/></geometry>
      </collision>
    </link>
  </xacro:macro>
</robot>
