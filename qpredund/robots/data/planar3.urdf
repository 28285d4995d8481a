<?xml version="1.0"?>
<!--
  The paper's planar three-link arm (unit links, base at the origin, joints about z) as a URDF, the
  same kinematics as qpredund.robots.PlanarArm([1, 1, 1]) and the same default limits (+-2 pi rad,
  1 rad/s). Frames link1_end, link2_end, link3_end are the ends of the links (control points).
-->
<robot name="planar3">
  <link name="base"/>
  <link name="link1"/>
  <link name="link2"/>
  <link name="link3"/>
  <link name="link1_end"/>
  <link name="link2_end"/>
  <link name="link3_end"/>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1" velocity="1"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1" velocity="1"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1" velocity="1"/>
  </joint>
  <joint name="link1_end_joint" type="fixed">
    <parent link="link1"/>
    <child link="link1_end"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="link2_end_joint" type="fixed">
    <parent link="link2"/>
    <child link="link2_end"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="link3_end_joint" type="fixed">
    <parent link="link3"/>
    <child link="link3_end"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
