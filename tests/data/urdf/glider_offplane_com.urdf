<?xml version="1.0"?>
<!-- A glider-like planar robot: fuselage on a planar root joint (normal +y, the x-z plane), an
     elevator on a revolute joint about y whose centre of mass is 52 um off the plane (as in a
     published glider model), and a prismatic trim mass without <limit>. -->
<robot name="glider">
  <link name="world"/>
  <link name="fuselage">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0015" iyz="0" izz="0.0015"/>
    </inertial>
  </link>
  <link name="elevator">
    <inertial>
      <origin xyz="-0.01 0.000052 0.0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="2e-6" ixy="1e-8" ixz="0" iyy="1.5e-6" iyz="2e-8" izz="2.5e-6"/>
    </inertial>
  </link>
  <link name="trim_mass">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="planar_base" type="planar">
    <parent link="world"/>
    <child link="fuselage"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="elevator_pin" type="revolute">
    <parent link="fuselage"/>
    <child link="elevator"/>
    <origin xyz="-0.2 0.003 0.01" rpy="0 0.05 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.9" upper="0.9" effort="1" velocity="10"/>
  </joint>
  <joint name="trim" type="prismatic">
    <parent link="fuselage"/>
    <child link="trim_mass"/>
    <origin xyz="0.05 -0.002 0"/>
    <axis xyz="1 0 0"/>
  </joint>
</robot>
