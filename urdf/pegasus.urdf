<?xml version="1.0"?>
<!--
  Pegasus 3-DOF arm (Amatrol), as described in Table 1 of
  "Position/Force control using sliding mode with an H-infinity attenuator to reduce rebounds
  in a mechanical system with a position constraint" (see docs/paper-notes.md).

  Provenance: lengths, masses, centres of mass and inertias are Table 1's values; everything
  else (visual geometry, the pedestal, the waist mass) is illustrative and dynamically inert.
  Units: SI (m, kg, kg m^2, rad). Gravity: 9.80665 m/s^2 along -z (set by pegasus, URDF has no
  gravity tag).

  Frames: world = base_link, z up. The shoulder axis passes through the origin, so the tip
  height is z_r = l1 sin q2 + l2 sin q3 as in the paper. Each arm link's frame has x along the
  link, so a link's centre of mass is (lc, 0, 0).

  Joints (URDF, *relative* angles):
    waist     q1      revolute about +z of base_link (yaw).
    shoulder  q2      revolute about -y of waist_link: q2 > 0 raises link 1 (elevation).
    elbow     q3-q2   revolute about -y of link1: RELATIVE angle of link 2 to link 1.
  The paper's q3 is the ABSOLUTE elevation of link 2 (notes E5): pegasus maps
  q_urdf = T q_paper with T = [[1,0,0],[0,1,0],[0,-1,1]].

  Inertias (notes E8): I1 = 0.000243 kg m^2 is the waist's inertia about z; I2 = 0.000068 and
  I3 = 0.000015 kg m^2 are the central inertias of links 1 and 2 about the two axes normal to
  the link (y and z of the link frame); axial inertia 1e-12 kg m^2 (slender rods: Table 1 has
  none; 1e-12 instead of 0 keeps every principal moment positive, as MuJoCo and Drake require,
  and changes M(q) by at most 1e-12 kg m^2, 1e-10 of its smallest diagonal entry). The payload
  (wrist, load cell, spring) is taken as included in m2 and lc2.

  Every inertia tensor here is physically valid (positive moments that satisfy the triangle
  inequality), so other engines load the file too (tests/test_urdf_check.py loads it in MuJoCo).

  spring_tip: a fixed frame at the free end of the spring, l2 = 0.297 m along link 2 (l2 includes
  tool and spring). It is the contact point with the wall.
-->
<robot name="pegasus">
  <material name="grey"><color rgba="0.55 0.55 0.58 1"/></material>
  <material name="dark"><color rgba="0.2 0.2 0.22 1"/></material>
  <material name="blue"><color rgba="0.12 0.35 0.85 1"/></material>
  <material name="orange"><color rgba="0.95 0.5 0.08 1"/></material>
  <material name="green"><color rgba="0.1 0.75 0.25 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.28"/></geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.29" rpy="0 0 0"/>
      <geometry><box size="0.3 0.3 0.02"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="waist" type="revolute">
    <parent link="base_link"/>
    <child link="waist_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1416" upper="3.1416" effort="20" velocity="6"/>
  </joint>

  <link name="waist_link">
    <!-- Table 1: I1 about the waist axis z. The waist only turns about z, so only izz enters
         the dynamics: ixx = iyy = izz make the tensor physically valid (the triangle
         inequality ixx + iyy >= izz holds) without changing them. The centre of mass is on the
         axis, so the mass never moves and has no effect either: 0.1 kg (illustrative; a
         moving body needs a positive mass in MuJoCo). -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.000243" ixy="0" ixz="0" iyy="0.000243" iyz="0" izz="0.000243"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.01" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.035" length="0.09"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="waist_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5708" upper="3.1416" effort="20" velocity="6"/>
  </joint>

  <link name="link1">
    <!-- Table 1: m1 = 0.38 kg, lc1 = 0.1485 m, I2 = 0.000068 kg m^2 about y and z. -->
    <inertial>
      <origin xyz="0.1485 0 0" rpy="0 0 0"/>
      <mass value="0.38"/>
      <inertia ixx="1e-12" ixy="0" ixz="0" iyy="0.000068" iyz="0" izz="0.000068"/>
    </inertial>
    <visual>
      <origin xyz="0.1485 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.018" length="0.297"/></geometry>
      <material name="blue"/>
    </visual>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.297 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.618" upper="2.618" effort="20" velocity="6"/>
  </joint>

  <link name="link2">
    <!-- Table 1: m2 = 0.34 kg, lc2 = 0.1485 m, I3 = 0.000015 kg m^2 about y and z. -->
    <inertial>
      <origin xyz="0.1485 0 0" rpy="0 0 0"/>
      <mass value="0.34"/>
      <inertia ixx="1e-12" ixy="0" ixz="0" iyy="0.000015" iyz="0" izz="0.000015"/>
    </inertial>
    <visual>
      <origin xyz="0.13 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.014" length="0.26"/></geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.024" length="0.05"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="spring_mount" type="fixed">
    <parent link="link2"/>
    <child link="spring_tip"/>
    <origin xyz="0.297 0 0" rpy="0 0 0"/>
  </joint>

  <link name="spring_tip">
    <visual>
      <origin xyz="-0.0185 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.008" length="0.037"/></geometry>
      <material name="green"/>
    </visual>
  </link>
</robot>
