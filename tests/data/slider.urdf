<?xml version="1.0"?>
<!-- A 1-DOF prismatic slider of mass 2 kg moving along +x, gravity along -z has no effect. -->
<robot name="slider">
  <link name="base"/>
  <joint name="slide" type="prismatic">
    <parent link="base"/>
    <child link="cart"/>
    <axis xyz="1 0 0"/>
    <limit lower="-10" upper="10" effort="100" velocity="100"/>
  </joint>
  <link name="cart">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="cart"/>
    <child link="tip"/>
    <origin xyz="0.1 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
