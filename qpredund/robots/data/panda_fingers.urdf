<?xml version="1.0"?>
<!--
  Franka Emika Panda, kinematics only (no meshes, no collision geometry, no inertias: Pinocchio
  builds a kinematic model without them). Joint origins, axes and limits follow the published
  franka_description URDF (modified DH: d1 = 0.333, d3 = 0.316, a4 = 0.0825, a5 = -0.0825,
  d5 = 0.384, a7 = 0.088, flange d = 0.107; hand rotated by -pi/4 about the flange z axis, tool
  centre point 0.1034 m beyond the hand frame).
  Position limits in rad; velocity limits 2.175 rad/s (joints 1-4) and 2.61 rad/s (joints 5-7);
  effort limits 87 N m (1-4) and 12 N m (5-7).
  Frames: panda_link0 (base) ... panda_link7, panda_link8 (flange), panda_hand, panda_hand_tcp.

  panda_fingers.urdf: this file (panda.urdf) plus two fixed frames at the fingertips of the open
  gripper, 0.04 m either side of the tool centre point along the hand's y axis (the real gripper
  opens to 0.08 m). Every other frame lies on joint 7's axis, so joint 7 moves no point control
  frame and the Sigma1^ of Eq. (21) is singular with point references only; a fingertip is off
  that axis. Used by the harvest_panda scenario.
-->
<robot name="panda">
  <link name="panda_link0"/>
  <link name="panda_link1"/>
  <link name="panda_link2"/>
  <link name="panda_link3"/>
  <link name="panda_link4"/>
  <link name="panda_link5"/>
  <link name="panda_link6"/>
  <link name="panda_link7"/>
  <link name="panda_link8"/>
  <link name="panda_hand"/>
  <link name="panda_hand_tcp"/>
  <link name="panda_leftfinger_tip"/>
  <link name="panda_rightfinger_tip"/>

  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.1750"/>
  </joint>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.1750"/>
  </joint>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.1750"/>
  </joint>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.1750"/>
  </joint>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.6100"/>
  </joint>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.6100"/>
  </joint>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.6100"/>
  </joint>
  <joint name="panda_joint8" type="fixed">
    <parent link="panda_link7"/>
    <child link="panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <joint name="panda_hand_joint" type="fixed">
    <parent link="panda_link8"/>
    <child link="panda_hand"/>
    <origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/>
  </joint>
  <joint name="panda_hand_tcp_joint" type="fixed">
    <parent link="panda_hand"/>
    <child link="panda_hand_tcp"/>
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
  </joint>
  <joint name="panda_leftfinger_tip_joint" type="fixed">
    <parent link="panda_hand"/>
    <child link="panda_leftfinger_tip"/>
    <origin xyz="0 0.04 0.1034" rpy="0 0 0"/>
  </joint>
  <joint name="panda_rightfinger_tip_joint" type="fixed">
    <parent link="panda_hand"/>
    <child link="panda_rightfinger_tip"/>
    <origin xyz="0 -0.04 0.1034" rpy="0 0 0"/>
  </joint>
</robot>
