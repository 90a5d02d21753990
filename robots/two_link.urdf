<?xml version="1.0"?>
<!--
  The two-link planar arm of the paper's simulation study (section 6, Table I), without payload.
  Both joints turn about -y, so the arm moves in the vertical x-z plane under gravity -z, q = 0 is
  the arm horizontal along +x and a positive angle lifts the arm. Inertias are about the centre of
  mass; only I_yy (the axis of rotation) enters the planar dynamics, the other two are chosen so the
  inertia tensor is physically valid. See robots/README.md for where every number comes from.
-->
<robot name="two_link">
  <link name="base"/>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1000" velocity="20" lower="-6.2832" upper="6.2832"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.216 0 0" rpy="0 0 0"/>
      <mass value="15.91"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.247" iyz="0" izz="0.247"/>
    </inertial>
    <visual>
      <origin xyz="0.216 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.03" length="0.432"/></geometry>
      <material name="link1_blue"><color rgba="0.20 0.40 0.80 1"/></material>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.432 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1000" velocity="20" lower="-6.2832" upper="6.2832"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.216 0 0" rpy="0 0 0"/>
      <mass value="11.36"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.177" iyz="0" izz="0.177"/>
    </inertial>
    <visual>
      <origin xyz="0.216 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.025" length="0.432"/></geometry>
      <material name="link2_orange"><color rgba="0.90 0.50 0.10 1"/></material>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.432 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
