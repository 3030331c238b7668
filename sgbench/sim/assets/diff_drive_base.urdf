<?xml version="1.0"?>
<!-- A differential-drive base after the paper's Aloha base: a 0.34 m radius footprint,
     driven through three root joints (x, y, yaw) by ManiSkill's forward-velocity base
     controller. Frames: base_link at the footprint centre on the floor, x forward. -->
<robot name="sgbench_diff_drive">
  <link name="root">
    <inertial><mass value="1e-3"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
  </link>
  <link name="root_x_link">
    <inertial><mass value="1e-3"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
  </link>
  <link name="root_y_link">
    <inertial><mass value="1e-3"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
  </link>
  <joint name="root_x_axis_joint" type="prismatic">
    <parent link="root"/><child link="root_x_link"/>
    <axis xyz="1 0 0"/><limit effort="1000" lower="-100" upper="100" velocity="5"/>
  </joint>
  <joint name="root_y_axis_joint" type="prismatic">
    <parent link="root_x_link"/><child link="root_y_link"/>
    <axis xyz="0 1 0"/><limit effort="1000" lower="-100" upper="100" velocity="5"/>
  </joint>
  <joint name="root_z_rotation_joint" type="continuous">
    <parent link="root_y_link"/><child link="base_link"/>
    <axis xyz="0 0 1"/><limit effort="1000" velocity="5"/>
  </joint>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.25"/><mass value="20"/>
      <inertia ixx="0.8" ixy="0" ixz="0" iyy="0.8" iyz="0" izz="1.2"/>
    </inertial>
    <!-- collision: the footprint disc as a cylinder clear of the floor -->
    <collision><origin xyz="0 0 0.3"/><geometry><cylinder radius="0.34" length="0.5"/></geometry></collision>
    <visual>
      <origin xyz="0 0 0.2"/><geometry><cylinder radius="0.34" length="0.3"/></geometry>
      <material name="body"><color rgba="0.25 0.27 0.30 1"/></material>
    </visual>
    <visual>
      <origin xyz="0.05 0 0.65"/><geometry><box size="0.08 0.08 0.6"/></geometry>
      <material name="mast"><color rgba="0.6 0.6 0.62 1"/></material>
    </visual>
    <visual>
      <!-- a nose, so the heading is visible from above -->
      <origin xyz="0.26 0 0.36"/><geometry><box size="0.12 0.1 0.04"/></geometry>
      <material name="nose"><color rgba="0.95 0.45 0.05 1"/></material>
    </visual>
  </link>
  <link name="camera_link">
    <inertial><mass value="1e-2"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
    <visual><geometry><box size="0.06 0.12 0.05"/></geometry>
      <material name="cam"><color rgba="0.1 0.1 0.1 1"/></material></visual>
  </link>
  <joint name="camera_joint" type="fixed">
    <parent link="base_link"/><child link="camera_link"/>
    <!-- 1.0 m up, pitched 15 degrees down -->
    <origin xyz="0.12 0 1.0" rpy="0 0.2618 0"/>
  </joint>
</robot>
