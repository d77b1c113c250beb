<?xml version="1.0"?>
<!-- A 2-link planar arm in the x-z plane, shoulder on a post at z = 1 m (tests of pegasus.viz). -->
<robot name="planar2">
  <material name="blue"><color rgba="0.12 0.35 0.85 1"/></material>
  <material name="orange"><color rgba="0.95 0.5 0.08 1"/></material>
  <link name="world_post">
    <visual>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="1.0"/></geometry>
    </visual>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="world_post"/>
    <child link="upper"/>
    <origin xyz="0 0 1.0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="50" velocity="10"/>
  </joint>
  <link name="upper">
    <inertial>
      <origin xyz="0.2 0 0"/><mass value="1.0"/>
      <inertia ixx="0.001" iyy="0.0137" izz="0.0137" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.02" length="0.4"/></geometry>
      <material name="blue"/>
    </visual>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper"/>
    <child link="fore"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="50" velocity="10"/>
  </joint>
  <link name="fore">
    <inertial>
      <origin xyz="0.15 0 0"/><mass value="0.6"/>
      <inertia ixx="0.0005" iyy="0.0047" izz="0.0047" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.015" length="0.3"/></geometry>
      <material name="orange"/>
    </visual>
  </link>
  <joint name="tool_mount" type="fixed">
    <parent link="fore"/>
    <child link="tool"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
