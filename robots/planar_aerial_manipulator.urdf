<?xml version="1.0"?>
<!-- Planar aerial manipulator (Welde & Kumar, Ex. 2). World x–z plane, gravity -z, angles about +y.
     No base joint: the problem file declares a planar free-flyer attached to base_link (as
     robot_state_publisher users write free-flyers). base_link: quadrotor, origin at its COM, thrust
     axis +z; m_q = 1.0 kg, J_q = 0.02 kg m^2. arm_joint: continuous about +y at l_q = 0.1 m below
     the quadrotor COM. arm_link: origin at the pivot, arm along -z, COM l_a = 0.25 m from the pivot;
     m_a = 0.3 kg, J_a = 0.005 kg m^2 about its COM. Closed-form flat output (arm frame's flat
     connection cost): system COM with the arm's orientation. -->
<robot name="planar_aerial_manipulator">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <link name="arm_link">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.005"/>
    </inertial>
  </link>
  <joint name="arm_joint" type="continuous">
    <parent link="base_link"/><child link="arm_link"/>
    <origin xyz="0 0 -0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
</robot>
