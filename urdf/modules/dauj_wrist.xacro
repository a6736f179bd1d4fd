<?xml version="1.0"?>
<!-- DAUJ spherical wrist (thesis 3.4, ch. 4): two intersecting joints at the wrist centre.

     `yaw_name` turns about `yaw_axis`, then `pitch_name` about `pitch_axis`, both through the
     wrist centre at `xyz` in `parent` (q4 = q5 of (3-53)). The two motor modules (wrist_m1,
     wrist_m3) drive these two joints together through the DAUJ relations (4-11)..(4-16); the
     description shows the kinematic joints, the assembly's metadata names the motors. The wrist
     mass (1.2 kg, 5.4.1) is split evenly between the two links, both centred on the wrist centre,
     so gravity sees it at the wrist centre as in (5.7). -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:macro name="dauj_wrist" params="name parent xyz yaw_name yaw_axis pitch_name pitch_axis
                                         lower upper effort velocity mass radius">
    <joint name="${yaw_name}" type="revolute">
      <parent link="${parent}"/>
      <child link="${yaw_name}_link"/>
      <origin xyz="${xyz}" rpy="0 0 0"/>
      <axis xyz="${yaw_axis}"/>
      <limit lower="${lower}" upper="${upper}" effort="${effort}" velocity="${velocity}"/>
      <dynamics damping="0" friction="0"/>
    </joint>
    <link name="${yaw_name}_link">
      <xacro:sphere_inertial m="${0.5 * mass}" r="${radius}" xyz="0 0 0"/>
      <visual>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <geometry><sphere radius="${radius}"/></geometry>
        <material name="mrr_blue"/>
      </visual>
    </link>
    <joint name="${pitch_name}" type="revolute">
      <parent link="${yaw_name}_link"/>
      <child link="${pitch_name}_link"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <axis xyz="${pitch_axis}"/>
      <limit lower="${lower}" upper="${upper}" effort="${effort}" velocity="${velocity}"/>
      <dynamics damping="0" friction="0"/>
    </joint>
    <link name="${pitch_name}_link">
      <xacro:sphere_inertial m="${0.5 * mass}" r="${radius}" xyz="0 0 0"/>
      <visual>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <geometry><sphere radius="${0.8 * radius}"/></geometry>
        <material name="mrr_dark"/>
      </visual>
      <collision>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <geometry><sphere radius="${radius}"/></geometry>
      </collision>
    </link>
  </xacro:macro>
</robot>
