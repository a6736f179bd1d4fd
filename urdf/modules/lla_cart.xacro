<?xml version="1.0"?>
<!-- The mobile base: ESI L-LMA tracked cart (thesis 5.3.2), 0.700 x 0.510 x 0.170 m.

     The cart link is fixed to `parent` (frame mrr_base: on the waist axis at ground level).
     The arm's zero direction (+y) points to the cart's front; the front edge is `axis_to_front`
     ahead of the waist axis (App. B, elbowink2.m: 700 - 620/2 = 390 mm). The next module mounts
     on the cart top, on the waist axis. -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:macro name="lla_cart" params="name parent length width height axis_to_front mass">
    <joint name="${name}_joint" type="fixed">
      <parent link="${parent}"/>
      <child link="${name}"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
    </joint>
    <link name="${name}">
      <xacro:box_inertial m="${mass}" a="${width}" b="${length}" c="${height}"
                          xyz="0 ${axis_to_front - 0.5 * length} ${0.5 * height}"/>
      <visual>
        <origin xyz="0 ${axis_to_front - 0.5 * length} ${0.6 * height}" rpy="0 0 0"/>
        <geometry><box size="${0.8 * width} ${length} ${0.8 * height}"/></geometry>
        <material name="mrr_yellow"/>
      </visual>
      <visual>
        <origin xyz="${0.4 * width} ${axis_to_front - 0.5 * length} ${0.35 * height}" rpy="0 0 0"/>
        <geometry><box size="${0.2 * width} ${length} ${0.7 * height}"/></geometry>
        <material name="mrr_dark"/>
      </visual>
      <visual>
        <origin xyz="${-0.4 * width} ${axis_to_front - 0.5 * length} ${0.35 * height}" rpy="0 0 0"/>
        <geometry><box size="${0.2 * width} ${length} ${0.7 * height}"/></geometry>
        <material name="mrr_dark"/>
      </visual>
      <collision>
        <origin xyz="0 ${axis_to_front - 0.5 * length} ${0.5 * height}" rpy="0 0 0"/>
        <geometry><box size="${width} ${length} ${height}"/></geometry>
      </collision>
    </link>
  </xacro:macro>
</robot>
