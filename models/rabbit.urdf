<?xml version="1.0"?>
<!-- RABBIT, the planar five-link point-footed biped (Chevallereau et al. testbed), with the
     parameters of Table 1 of Amiri & Salarieh, "Optimal Motion Generation of the Bipedal
     Under-Actuated Planar Robot for Stair Climbing". Conventions: docs/coordinates.md.
     Sagittal plane x-z, every joint about +y; the torso frame origin is the hip; each leg hangs
     along -z of its link frames (knee at z = -0.4 of the femur frame, foot at z = -0.4 of the
     tibia frame). joint angle = child pitch - parent pitch, so a positive knee angle is a
     human-like flexion and the knee limits [0, 2.4] rad forbid hyperextension. The legs are
     offset by +-0.06 m along y for display only: off-plane offsets do not change planar dynamics. -->
<robot name="rabbit">
  <material name="torso_grey"><color rgba="0.55 0.55 0.58 1"/></material>
  <material name="joint_black"><color rgba="0.12 0.12 0.12 1"/></material>
  <material name="left_leg"><color rgba="0.85 0.33 0.10 1"/></material>
  <material name="right_leg"><color rgba="0.10 0.45 0.80 1"/></material>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <mass value="20.0"/>
      <inertia ixx="2.22" ixy="0" ixz="0" iyy="2.22" iyz="0" izz="2.22"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.3125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.625"/></geometry>
      <material name="torso_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="joint_black"/>
    </visual>
  </link>
  <link name="head">
    <visual>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="torso_grey"/>
    </visual>
  </link>
  <joint name="head_joint" type="fixed">
    <parent link="torso"/>
    <child link="head"/>
    <origin xyz="0 0 0.625" rpy="0 0 0"/>
  </joint>
  <link name="left_femur">
    <inertial>
      <origin xyz="0 0 -0.163" rpy="0 0 0"/>
      <mass value="6.8"/>
      <inertia ixx="1.08" ixy="0" ixz="0" iyy="1.08" iyz="0" izz="1.08"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.4"/></geometry>
      <material name="left_leg"/>
    </visual>
  </link>
  <link name="left_tibia">
    <inertial>
      <origin xyz="0 0 -0.128" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.93" ixy="0" ixz="0" iyy="0.93" iyz="0" izz="0.93"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.016" length="0.4"/></geometry>
      <material name="left_leg"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="joint_black"/>
    </visual>
  </link>
  <link name="left_foot">
    <visual>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <geometry><sphere radius="0.022"/></geometry>
      <material name="joint_black"/>
    </visual>
  </link>
  <joint name="left_hip" type="revolute">
    <parent link="torso"/>
    <child link="left_femur"/>
    <origin xyz="0 0.06 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="150" velocity="10"/>
  </joint>
  <joint name="left_knee" type="revolute">
    <parent link="left_femur"/>
    <child link="left_tibia"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="2.4" effort="150" velocity="10"/>
  </joint>
  <joint name="left_foot_joint" type="fixed">
    <parent link="left_tibia"/>
    <child link="left_foot"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
  </joint>
  <link name="right_femur">
    <inertial>
      <origin xyz="0 0 -0.163" rpy="0 0 0"/>
      <mass value="6.8"/>
      <inertia ixx="1.08" ixy="0" ixz="0" iyy="1.08" iyz="0" izz="1.08"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.4"/></geometry>
      <material name="right_leg"/>
    </visual>
  </link>
  <link name="right_tibia">
    <inertial>
      <origin xyz="0 0 -0.128" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.93" ixy="0" ixz="0" iyy="0.93" iyz="0" izz="0.93"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.016" length="0.4"/></geometry>
      <material name="right_leg"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="joint_black"/>
    </visual>
  </link>
  <link name="right_foot">
    <visual>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <geometry><sphere radius="0.022"/></geometry>
      <material name="joint_black"/>
    </visual>
  </link>
  <joint name="right_hip" type="revolute">
    <parent link="torso"/>
    <child link="right_femur"/>
    <origin xyz="0 -0.06 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="150" velocity="10"/>
  </joint>
  <joint name="right_knee" type="revolute">
    <parent link="right_femur"/>
    <child link="right_tibia"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="2.4" effort="150" velocity="10"/>
  </joint>
  <joint name="right_foot_joint" type="fixed">
    <parent link="right_tibia"/>
    <child link="right_foot"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
  </joint>
</robot>
