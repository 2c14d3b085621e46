<?xml version="1.0"?>
<!-- Cart-pole: no geometric flat output exists (the verdict must say `none`). World x–z plane,
     gravity -z. base_x: prismatic cart along +x (m_c = 1.0 kg). pole_joint: continuous about +y at
     the cart origin; the pole's COM is l = 0.5 m along its +z axis (upright at pole_joint = 0);
     m_p = 0.1 kg, J_p = 0.00833 kg m^2 about its COM. The cart is pushed along x. -->
<robot name="cartpole">
  <link name="world"/>
  <link name="cart">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="pole">
    <inertial>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.008333333333333333" ixy="0" ixz="0" iyy="0.008333333333333333" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="base_x" type="prismatic">
    <parent link="world"/><child link="cart"/>
    <axis xyz="1 0 0"/><limit lower="-1000" upper="1000" effort="100" velocity="100"/>
  </joint>
  <joint name="pole_joint" type="continuous">
    <parent link="cart"/><child link="pole"/>
    <axis xyz="0 1 0"/>
  </joint>
</robot>
