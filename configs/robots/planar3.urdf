<?xml version="1.0"?>
<!--
  The "simple three degree of freedom planar arm" of the appendix of Whitcomb & Koditschek
  (NATUG 1990), whose Coriolis element c_{1,2} the paper prints:

    c_{1,2} = -(2 qd1 + qd2) l1 l2 (m2 + m3) sin q2
              -(2 qd1 + qd2 + qd3) l1 l3 m3 sin(q2 + q3)

  That expression holds for links of lengths l_i whose masses m_i sit at their distal ends
  (no lc_i appears in it), so each link's centre of mass is placed at its tip. A point mass
  has no rotational inertia, which URDF (and any rigid-body solver) cannot represent, so each
  mass is a small solid sphere of radius 0.05 m, I = 2/5 m r^2. Those constant inertias add
  constants to M(q) and leave every Coriolis term, c_{1,2} included, unchanged.

  l1 = 0.40 m, l2 = 0.30 m, l3 = 0.20 m; m1 = 3 kg, m2 = 2 kg, m3 = 1 kg. All axes are z: the
  arm moves in the horizontal plane, so gravity exerts no torque.
-->
<robot name="planar3">
  <!-- Colours of the visuals (drawn by Foxglove's 3D panel from /robot_description); the
       visuals are sized from each link's length and play no part in the dynamics. -->
  <material name="grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="blue"><color rgba="0.20 0.40 0.75 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.18 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.05"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="joint1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="100" velocity="10"/>
  </joint>
  <link name="link1">
    <visual>
      <origin xyz="0.20 0 0" rpy="0 0 0"/>
      <geometry><box size="0.40 0.05 0.03"/></geometry>
      <material name="orange"/>
    </visual>
    <inertial>
      <origin xyz="0.40 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.003" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.003"/>
    </inertial>
  </link>

  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.40 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="60" velocity="10"/>
  </joint>
  <link name="link2">
    <visual>
      <origin xyz="0.15 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.30 0.04 0.03"/></geometry>
      <material name="blue"/>
    </visual>
    <inertial>
      <origin xyz="0.30 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>
    </inertial>
  </link>

  <joint name="joint3" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.30 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="30" velocity="10"/>
  </joint>
  <link name="link3">
    <visual>
      <origin xyz="0.10 0 0.06" rpy="0 0 0"/>
      <geometry><box size="0.20 0.03 0.03"/></geometry>
      <material name="orange"/>
    </visual>
    <inertial>
      <origin xyz="0.20 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>

  <joint name="tool_mount" type="fixed">
    <parent link="link3"/>
    <child link="tool"/>
    <origin xyz="0.20 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <visual>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
</robot>
