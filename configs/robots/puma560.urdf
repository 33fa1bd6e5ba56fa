<?xml version="1.0"?>
<!--
  Unimation PUMA 560 with the kinematic and inertial parameters of
    B. Armstrong, O. Khatib and J. Burdick, "The Explicit Dynamic Model and Inertial
    Parameters of the PUMA 560 Arm", Proc. IEEE ICRA 1986, pp. 510-518,
  in their modified Denavit-Hartenberg (Craig) convention, as tabulated in P. Corke's Robotics
  Toolbox (mdl_puma560akb).

  Modified DH row i (alpha_{i-1}, a_{i-1}, d_i) becomes the URDF joint origin
    xyz = (a_{i-1}, -d_i sin(alpha_{i-1}), d_i cos(alpha_{i-1})),  rpy = (alpha_{i-1}, 0, 0),
  with the joint about z of link i's frame. Each link's <inertial> is the centre of mass r_i
  and the inertia about it, both in link i's frame, exactly as AKB list them:

    link  alpha   a        d        m      r (m)                    Ixx     Iyy     Izz
    1     0       0        0        -      0 0 0                    -       -       0.35
    2     -pi/2   0        0.2435   17.4   0.068  0.006 -0.016      0.130   0.524   0.539
    3     0       0.4318   -0.0934  4.8    0     -0.070  0.014      0.066   0.0125  0.066
    4     pi/2    -0.0203  0.4331   0.82   0      0     -0.019      1.8e-3  1.8e-3  1.3e-3
    5     -pi/2   0        0        0.34   0      0      0          0.3e-3  0.3e-3  0.4e-3
    6     pi/2    0        0        0.09   0      0      0.032      0.15e-3 0.15e-3 0.04e-3

  Link 1: AKB identify only its inertia about the joint-1 axis (Izz = 0.35 kg m^2); its mass
  and other moments never enter a joint torque while its centre of mass lies on that axis.
  URDF needs a positive mass and a physically consistent tensor, so link 1 carries a nominal
  1 kg on the axis and Ixx = Iyy = 0.35; the joint torques are those of AKB's model.
  Motor rotor inertias and gear ratios (also in AKB) belong to the plant's drive models.
  Joint limits follow the toolbox's qlim; effort limits are nominal peak torques and are not
  used by the rigid-body dynamics. Frame 0 has z up, so gravity is (0, 0, -9.80665).
-->
<robot name="puma560">
  <!-- Colours of the visuals (drawn by Foxglove's 3D panel from /robot_description); the
       visuals are sized from each link's length and play no part in the dynamics. -->
  <material name="grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="blue"><color rgba="0.20 0.40 0.75 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.18 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.33" rpy="0 0 0"/>
      <geometry><cylinder radius="0.10" length="0.66"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="waist" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.7925" upper="2.7925" effort="97.6" velocity="8"/>
  </joint>
  <link name="link1">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.20"/></geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <origin xyz="0 0.12 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.2435"/></geometry>
      <material name="grey"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.35" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0.35"/>
    </inertial>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0.2435 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.7854" upper="3.9270" effort="186.4" velocity="8"/>
  </joint>
  <link name="link2">
    <visual>
      <origin xyz="0.2159 0 0" rpy="0 0 0"/>
      <geometry><box size="0.55 0.14 0.12"/></geometry>
      <material name="orange"/>
    </visual>
    <inertial>
      <origin xyz="0.068 0.006 -0.016" rpy="0 0 0"/>
      <mass value="17.4"/>
      <inertia ixx="0.130" ixy="0" ixz="0" iyy="0.524" iyz="0" izz="0.539"/>
    </inertial>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.4318 0 -0.0934" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.9270" upper="0.7854" effort="89.4" velocity="8"/>
  </joint>
  <link name="link3">
    <visual>
      <origin xyz="-0.0203 -0.2166 0" rpy="0 0 0"/>
      <geometry><box size="0.08 0.4331 0.08"/></geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.0934" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="grey"/>
    </visual>
    <inertial>
      <origin xyz="0 -0.070 0.014" rpy="0 0 0"/>
      <mass value="4.8"/>
      <inertia ixx="0.066" ixy="0" ixz="0" iyy="0.0125" iyz="0" izz="0.066"/>
    </inertial>
  </link>

  <joint name="wrist_roll" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="-0.0203 -0.4331 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9199" upper="2.9671" effort="24.2" velocity="10"/>
  </joint>
  <link name="link4">
    <visual>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.06"/></geometry>
      <material name="blue"/>
    </visual>
    <inertial>
      <origin xyz="0 0 -0.019" rpy="0 0 0"/>
      <mass value="0.82"/>
      <inertia ixx="1.8e-3" ixy="0" ixz="0" iyy="1.8e-3" iyz="0" izz="1.3e-3"/>
    </inertial>
  </link>

  <joint name="wrist_bend" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7453" upper="1.7453" effort="20.1" velocity="10"/>
  </joint>
  <link name="link5">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.035"/></geometry>
      <material name="blue"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.34"/>
      <inertia ixx="0.3e-3" ixy="0" ixz="0" iyy="0.3e-3" iyz="0" izz="0.4e-3"/>
    </inertial>
  </link>

  <joint name="flange" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.6426" upper="4.6426" effort="21.3" velocity="10"/>
  </joint>
  <link name="link6">
    <visual>
      <origin xyz="0 0 0.056" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.02"/></geometry>
      <material name="dark"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.032" rpy="0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="0.15e-3" ixy="0" ixz="0" iyy="0.15e-3" iyz="0" izz="0.04e-3"/>
    </inertial>
  </link>
</robot>
