<?xml version="1.0"?>
<!-- Planar 4-DoF arm for the paper's Scenarios 1-4 (retarget/paper.py); see README.md.
     Four revolute joints about z, links of 0.5 m along each link's local x axis, the arm moves in
     the x-y plane (y = the paper's vertical axis). Fixed base at the world origin. -->
<robot name="planar4">
  <material name="base_grey"><color rgba="0.35 0.35 0.35 1"/></material>
  <material name="link1_colour"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="link2_colour"><color rgba="0.25 0.65 0.35 1"/></material>
  <material name="link3_colour"><color rgba="0.90 0.55 0.15 1"/></material>
  <material name="link4_colour"><color rgba="0.70 0.25 0.60 1"/></material>
  <material name="ee_red"><color rgba="0.85 0.10 0.10 1"/></material>
  <link name="base_link">
    <visual><origin xyz="0 0 -0.03" rpy="0 0 0"/><geometry><box size="0.12 0.12 0.04"/></geometry><material name="base_grey"/></visual>
  </link>
  <link name="link1">
    <inertial><origin xyz="0.25 0 0" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0210" iyz="0" izz="0.0210"/></inertial>
    <visual><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.015" length="0.5"/></geometry><material name="link1_colour"/></visual>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.04"/></geometry><material name="link1_colour"/></visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="10" velocity="0.5"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.25 0 0" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0210" iyz="0" izz="0.0210"/></inertial>
    <visual><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.015" length="0.5"/></geometry><material name="link2_colour"/></visual>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.04"/></geometry><material name="link2_colour"/></visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="10" velocity="0.5"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0.25 0 0" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0210" iyz="0" izz="0.0210"/></inertial>
    <visual><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.015" length="0.5"/></geometry><material name="link3_colour"/></visual>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.04"/></geometry><material name="link3_colour"/></visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="10" velocity="0.5"/>
  </joint>
  <link name="link4">
    <inertial><origin xyz="0.25 0 0" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0210" iyz="0" izz="0.0210"/></inertial>
    <visual><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.015" length="0.5"/></geometry><material name="link4_colour"/></visual>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.04"/></geometry><material name="link4_colour"/></visual>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="10" velocity="0.5"/>
  </joint>
  <link name="end_effector">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.02"/></geometry><material name="ee_red"/></visual>
  </link>
  <joint name="end_effector_joint" type="fixed">
    <parent link="link4"/><child link="end_effector"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
</robot>
