<?xml version="1.0"?>
<!-- Planar aerial manipulator with a two-link arm: a shape space of dimension 2. World x–z plane,
     gravity -z, angles about +y. No base joint: the problem file declares a planar free-flyer
     attached to base_link. base_link: quadrotor, origin at its COM, thrust axis +z; m_q = 1.0 kg,
     J_q = 0.02 kg m^2. shoulder: continuous about +y, 0.1 m below the quadrotor COM. upper_arm:
     along -z, 0.3 m, COM 0.15 m from the shoulder, 0.3 kg, 0.004 kg m^2. elbow: continuous at the
     end of the upper arm. forearm: along -z, COM 0.12 m from the elbow, 0.2 kg, 0.002 kg m^2. -->
<robot name="planar_aerial_manipulator_2link">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.004"/>
    </inertial>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <joint name="shoulder" type="continuous">
    <parent link="base_link"/><child link="upper_arm"/>
    <origin xyz="0 0 -0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="elbow" type="continuous">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
</robot>
