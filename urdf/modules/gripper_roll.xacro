<?xml version="1.0"?>
<!-- Gripper roll module with a simple two-finger gripper.

     The roll joint `name` sits at `xyz` in `parent` (the wrist centre, q6 = q4 of (3-53)) and
     turns about `axis`, the gripper axis. `${name}_link` carries the roll motor on the axis;
     `${name}_hand` (its local z along the gripper axis, via `axis_rpy`) carries the palm and two
     fixed fingers; the grasp itself is a constraint made by the simulator, so the fingers have
     no joints and the arm keeps exactly its actuated joints. The frames `wrist_frame` (at the
     roll joint) and `tool_frame` (`length` along the gripper axis, the grasp point) keep the base
     orientation at the zero pose, as g_st(0) of (3-1). -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:macro name="gripper_roll" params="name parent xyz axis axis_rpy lower upper effort
                                           velocity motor_mass hand_mass length tool_xyz
                                           wrist_frame tool_frame">
    <joint name="${name}" type="revolute">
      <parent link="${parent}"/>
      <child link="${name}_link"/>
      <origin xyz="${xyz}" rpy="0 0 0"/>
      <axis xyz="${axis}"/>
      <limit lower="${lower}" upper="${upper}" effort="${effort}" velocity="${velocity}"/>
      <dynamics damping="0" friction="0"/>
    </joint>
    <link name="${name}_link">
      <xacro:cylinder_inertial m="${motor_mass}" r="0.035" h="0.08" xyz="0 0 0" rpy="${axis_rpy}"/>
      <visual>
        <origin xyz="0 0 0" rpy="${axis_rpy}"/>
        <geometry><cylinder radius="0.035" length="0.08"/></geometry>
        <material name="mrr_dark"/>
      </visual>
    </link>
    <joint name="${name}_hand_joint" type="fixed">
      <parent link="${name}_link"/>
      <child link="${name}_hand"/>
      <origin xyz="0 0 0" rpy="${axis_rpy}"/>
    </joint>
    <link name="${name}_hand">
      <xacro:box_inertial m="${hand_mass}" a="0.08" b="0.03" c="${0.6 * length}"
                          xyz="0 0 ${0.6 * length}"/>
      <visual>
        <origin xyz="0 0 ${0.55 * length}" rpy="0 0 0"/>
        <geometry><box size="0.09 0.035 0.02"/></geometry>
        <material name="mrr_grey"/>
      </visual>
      <visual>
        <origin xyz="0.03 0 ${0.8 * length}" rpy="0 0 0"/>
        <geometry><box size="0.012 0.025 ${0.5 * length}"/></geometry>
        <material name="mrr_dark"/>
      </visual>
      <visual>
        <origin xyz="-0.03 0 ${0.8 * length}" rpy="0 0 0"/>
        <geometry><box size="0.012 0.025 ${0.5 * length}"/></geometry>
        <material name="mrr_dark"/>
      </visual>
      <collision>
        <origin xyz="0 0 ${0.55 * length}" rpy="0 0 0"/>
        <geometry><box size="0.09 0.035 0.02"/></geometry>
      </collision>
    </link>
    <xacro:mrr_frame name="${wrist_frame}" parent="${name}_link" xyz="0 0 0"/>
    <xacro:mrr_frame name="${tool_frame}" parent="${name}_link" xyz="${tool_xyz}"/>
  </xacro:macro>
</robot>
