<?xml version="1.0"?>
<!--
  GMF Robotics A-500 SCARA: the two primary revolute axes used in Whitcomb & Koditschek,
  "Transputers at Work: Real-Time Distributed Robot Control" (NATUG 1990), section 5.3.

  Joint names and the paper's labels:
    shoulder  = the paper's "link 1": 14" NSK direct-drive variable-reluctance motor, 250 N m
                static torque, no gearbox.
    elbow     = the paper's "link 0": Fanuc Model 1-0 brushless DC motor, 16 N m maximum,
                through a 47:1 spiroidal gear (16 x 47 = 752 N m at the link before losses).
  Chain order here is base -> shoulder -> elbow, so the shoulder is joint index 0 and the
  elbow joint index 1: configs name joints, never the paper's link numbers.

  Both axes are vertical (z), so gravity exerts no torque on them.

  The paper gives drive facts but no masses or lengths. The values below are chosen to be
  plausible for a 1980s SCARA of this class, not measured on the A-500:
  - Lengths: shoulder-elbow 0.40 m, elbow-tool 0.30 m (0.70 m reach). Arms of the same class
    have similar proportions (Adept One: about 0.425 m + 0.375 m, 0.8 m reach).
  - Upper arm (upper_arm): a 12 kg aluminium casting over 0.40 m (centre at 0.20 m) plus the
    elbow drive (Fanuc motor and 47:1 gear, about 8 kg) at the elbow, 0.40 m: 20 kg with its
    centre of mass at (12*0.20 + 8*0.40)/20 = 0.28 m. Izz about that centre: rod
    12*0.40^2/12 = 0.16, offsets 12*0.08^2 = 0.077 and 8*0.12^2 = 0.115, drive's own 0.02:
    0.37 kg m^2. Iyy nearly equal (slender link), Ixx small (0.03).
  - Forearm (forearm): a 6 kg arm over 0.30 m plus the quill / tool assembly (about 4 kg) at
    the tip: 10 kg, centre at (6*0.15 + 4*0.30)/10 = 0.21 m. Izz about it:
    6*0.30^2/12 = 0.045 + 6*0.06^2 = 0.022 + 4*0.09^2 = 0.032, about 0.10 kg m^2.
  - Effort limits are the paper's drive ratings at the link: 250 N m (shoulder) and
    16 N m x 47 = 752 N m (elbow).
  - Velocity limits are not in the paper. Its figure 4 moves the shoulder as 1.0 sin(pi t),
    pi rad/s at the start, so the shoulder's limit must lie above that: 6 rad/s, about one
    revolution per second, what large direct-drive motors of the time reached. The elbow's
    4 rad/s is the Fanuc motor's 3000 rpm through the 47:1 gear (6.7 rad/s) with margin. The elbow motor's rotor inertia reflected through the
    gear (47^2 J_rotor) belongs to the drive model of the plant, not to this rigid-body file.
  With these values the two-link constants of DESIGN.md are
    a1 = I1 + I2 + m1 lc1^2 + m2 (l1^2 + lc2^2) = 4.079 kg m^2,
    a2 = m2 l1 lc2 = 0.84 kg m^2,  a3 = I2 + m2 lc2^2 = 0.541 kg m^2.
-->
<robot name="gmf_a500">
  <!-- Colours of the visuals (drawn by Foxglove's 3D panel from /robot_description); the
       visuals are sized from each link's length and play no part in the dynamics. -->
  <material name="grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="blue"><color rgba="0.20 0.40 0.75 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.18 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.30" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.60"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.60" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.62" upper="2.62" effort="250" velocity="6.0"/>
  </joint>

  <link name="upper_arm">
    <visual>
      <origin xyz="0.20 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.52 0.16 0.10"/></geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.14"/></geometry>
      <material name="dark"/>
    </visual>
    <inertial>
      <origin xyz="0.28 0 0" rpy="0 0 0"/>
      <mass value="20.0"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.36" iyz="0" izz="0.37"/>
    </inertial>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.40 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.53" upper="2.53" effort="752" velocity="4.0"/>
  </joint>

  <link name="forearm">
    <visual>
      <origin xyz="0.15 0 0.14" rpy="0 0 0"/>
      <geometry><box size="0.38 0.12 0.08"/></geometry>
      <material name="blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.10"/></geometry>
      <material name="dark"/>
    </visual>
    <inertial>
      <origin xyz="0.21 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.012" ixy="0" ixz="0" iyy="0.095" iyz="0" izz="0.10"/>
    </inertial>
  </link>

  <!-- The tool flange: a massless frame for the 3-D view and for payloads. -->
  <joint name="tool_mount" type="fixed">
    <parent link="forearm"/>
    <child link="tool_flange"/>
    <origin xyz="0.30 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tool_flange">
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.30"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
</robot>
