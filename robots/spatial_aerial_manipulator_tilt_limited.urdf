<?xml version="1.0"?>
<!-- Spatial aerial manipulator with the tilt limited to [0.2, pi - 0.2]: S = S^1 x interval
     (pan continuous, tilt revolute); symmetry SE(3). Otherwise as spatial_aerial_manipulator.urdf.
     World frame: z up, gravity -z. No base joint: the problem file declares a spatial free-flyer
     attached to base_link (as robot_state_publisher users write flying robots).
     base_link: quadrotor, origin at its COM, thrust along body +z through the COM;
       m = 1.2 kg, I = diag(0.015, 0.015, 0.028) kg m^2.
     pan_joint: continuous about body +z, 0.08 m below the quadrotor COM.
     pan_link: the pan bracket, m = 0.06 kg, COM 0.02 m below the pan joint.
     tilt_joint: about the pan link's +y, 0.04 m below the pan joint; at tilt = 0 the arm hangs
       along the pan link's -z (aligned with the pan axis: the singular configurations).
     arm_link: m = 0.25 kg, COM 0.2 m from the tilt axis along its -z, I = diag(0.004, 0.004, 0.0004)
       about its COM.
     The visual and collision elements do not touch the dynamics. -->
<robot name="spatial_aerial_manipulator_tilt_limited">
  <material name="carbon"><color rgba="0.15 0.15 0.15 1.0"/></material>
  <material name="aluminium"><color rgba="0.75 0.75 0.8 1.0"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.015" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.028"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.45 0.45 0.06"/></geometry>
      <material name="carbon"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.3" length="0.08"/></geometry>
    </collision>
  </link>
  <link name="pan_link">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="0.00003" ixy="0" ixz="0" iyy="0.00003" iyz="0" izz="0.00002"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.04"/></geometry>
      <material name="aluminium"/>
    </visual>
  </link>
  <link name="arm_link">
    <inertial>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.0004"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.012" length="0.4"/></geometry>
      <material name="aluminium"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.4"/></geometry>
    </collision>
  </link>
  <joint name="pan_joint" type="continuous">
    <parent link="base_link"/><child link="pan_link"/>
    <origin xyz="0 0 -0.08" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="2.0" velocity="6.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="tilt_joint" type="revolute">
    <parent link="pan_link"/><child link="arm_link"/>
    <origin xyz="0 0 -0.04" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.2" upper="2.94159265359" effort="2.0" velocity="6.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
</robot>
