<?xml version="1.0"?>
<!-- Planar rocket (Welde & Kumar, Ex. 1). World x–z plane, gravity -z, angles about +y (positive
     turns +z towards +x). The base is three URDF joints from `world`: base_x, base_z (prismatic)
     and base_pitch (continuous about +y). base_link: origin at the COM, body axis +z; mass m = 0.5 kg,
     pitch inertia J = 0.015 kg m^2. The gimballed thrust acts at `thrust_point`, r = 0.3 m behind
     the COM on the body axis. Closed-form flat output: COM + J/(m r) b = 0.1 m ahead of the COM. -->
<robot name="planar_rocket">
  <link name="world"/>
  <link name="x_link"/>
  <link name="z_link"/>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.015" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.015"/>
    </inertial>
  </link>
  <link name="thrust_point"/>
  <joint name="base_x" type="prismatic">
    <parent link="world"/><child link="x_link"/>
    <axis xyz="1 0 0"/><limit lower="-1000" upper="1000" effort="0" velocity="100"/>
  </joint>
  <joint name="base_z" type="prismatic">
    <parent link="x_link"/><child link="z_link"/>
    <axis xyz="0 0 1"/><limit lower="-1000" upper="1000" effort="0" velocity="100"/>
  </joint>
  <joint name="base_pitch" type="continuous">
    <parent link="z_link"/><child link="base_link"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="thrust_mount" type="fixed">
    <parent link="base_link"/><child link="thrust_point"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
  </joint>
</robot>
