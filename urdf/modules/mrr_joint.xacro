<?xml version="1.0"?>
<!-- MRR joint module with its link tube (thesis 2.1, Fig. 2-4/2-5).

     The revolute joint `name` sits at `xyz` in the frame of `parent` and turns about `axis`.
     Link `${name}_link` is the module's output side: the housing (motor, harmonic drive, torque
     sensor, brake, DSP board) as a solid cylinder on the joint axis, mass `housing_mass`.
     Link `${name}_tube` is the link tube, a solid cylinder from the joint origin to the vector
     `tube` (the next module's mount), mass `tube_mass`. All frames keep the base orientation at
     the zero pose, so the joint axes are those of the product-of-exponentials model (3-3).
     `housing_rpy` / `tube_rpy` turn a solid's local z onto the joint axis / the tube vector;
     `tube_center` is half the tube vector. Friction and damping are zero here: the module
     firmware (torque control, friction model) owns them. -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:macro name="mrr_joint" params="name parent xyz axis lower upper effort velocity
                                        housing_mass housing_radius housing_length housing_rpy
                                        tube_mass tube_radius tube_length tube_center tube_rpy">
    <joint name="${name}" type="revolute">
      <parent link="${parent}"/>
      <child link="${name}_link"/>
      <origin xyz="${xyz}" rpy="0 0 0"/>
      <axis xyz="${axis}"/>
      <limit lower="${lower}" upper="${upper}" effort="${effort}" velocity="${velocity}"/>
      <dynamics damping="0" friction="0"/>
    </joint>
    <link name="${name}_link">
      <xacro:cylinder_inertial m="${housing_mass}" r="${housing_radius}" h="${housing_length}"
                               xyz="0 0 0" rpy="${housing_rpy}"/>
      <visual>
        <origin xyz="0 0 0" rpy="${housing_rpy}"/>
        <geometry><cylinder radius="${housing_radius}" length="${housing_length}"/></geometry>
        <material name="mrr_blue"/>
      </visual>
      <collision>
        <origin xyz="0 0 0" rpy="${housing_rpy}"/>
        <geometry><cylinder radius="${housing_radius}" length="${housing_length}"/></geometry>
      </collision>
    </link>
    <joint name="${name}_tube_joint" type="fixed">
      <parent link="${name}_link"/>
      <child link="${name}_tube"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
    </joint>
    <link name="${name}_tube">
      <xacro:cylinder_inertial m="${tube_mass}" r="${tube_radius}" h="${tube_length}"
                               xyz="${tube_center}" rpy="${tube_rpy}"/>
      <visual>
        <origin xyz="${tube_center}" rpy="${tube_rpy}"/>
        <geometry><cylinder radius="${tube_radius}" length="${tube_length}"/></geometry>
        <material name="mrr_grey"/>
      </visual>
      <collision>
        <origin xyz="${tube_center}" rpy="${tube_rpy}"/>
        <geometry><cylinder radius="${tube_radius}" length="${tube_length}"/></geometry>
      </collision>
    </link>
  </xacro:macro>
</robot>
