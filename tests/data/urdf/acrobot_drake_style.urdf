<?xml version="1.0"?>
<!-- An acrobot written as Drake's examples are (numbers of the underactuated-course acrobot:
     l1 = 1 m, m1 = m2 = 1 kg, lc1 = 0.5 m, lc2 = 1 m, Ic1 = 0.083, Ic2 = 0.33 kg m^2): the base is
     welded to a `world` that is never declared as a link, the joints sit 0.15 m and 0.1 m off the
     x-z plane along y (the motion stays in parallel x-z planes), with Drake <frame>s, a
     <transmission>, visuals with unnamed materials and a one-number mesh scale. -->
<robot xmlns="http://drake.mit.edu" name="Acrobot">
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><box size="0.2 0.2 0.2"/></geometry>
      <material><color rgba="0 1 0 1"/></material>
    </visual>
  </link>
  <link name="upper_link">
    <inertial>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="0.083" iyz="0" izz="1"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><mesh filename="package://acrobot/upper.obj" scale=".00254"/></geometry>
      <material><color rgba="1 0 0 1"/></material>
    </visual>
    <collision><geometry><cylinder length="1.1" radius="0.05"/></geometry></collision>
  </link>
  <link name="lower_link">
    <inertial>
      <origin xyz="0 0 -1" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="0.33" iyz="0" izz="1"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -1"/>
      <geometry><cylinder length="2.1" radius="0.05"/></geometry>
      <material name=""><color rgba="0 0 1 1"/></material>
    </visual>
  </link>
  <frame name="hand" link="lower_link" xyz="0 0 -2.1" rpy="0 0 0"/>
  <joint name="base_weld" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 0 0"/>
  </joint>
  <joint name="shoulder" type="continuous">
    <parent link="base_link"/>
    <child link="upper_link"/>
    <origin xyz="0 0.15 0"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0.1"/>
  </joint>
  <joint name="elbow" type="continuous">
    <parent link="upper_link"/>
    <child link="lower_link"/>
    <origin xyz="0 0.1 -1"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0.1"/>
  </joint>
  <transmission type="SimpleTransmission" name="elbow_trans">
    <actuator name="elbow_torque"/>
    <joint name="elbow"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
</robot>
