<?xml version="1.0"?>
<!--
  Robotiq 2F-85, modelled for shelfpick as a parallel-jaw equivalent (collision geometry at the
  real outer dimensions, not the vendor's meshes). Frame: origin at the mounting flange, z along
  the approach direction (out of the flange), x the closing axis.
    stroke 85 mm: each finger travels 0 (open) .. 42.5 mm (closed) along x
    pads 22 mm (y) x 37.5 mm (z), centred on the pinch point 156 mm from the flange
    outer width when open: 2 x (42.5 + 31.8) = 148.6 mm
  The real fingers are a four-bar linkage driven by one motor; PyBullet ignores mimic joints,
  so both prismatic fingers are commanded to the same opening (shelfpick.execution.gripper).
-->
<robot name="robotiq_2f85">
  <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="pad"><color rgba="0.35 0.35 0.35 1"/></material>
  <material name="camera"><color rgba="0.1 0.1 0.5 1"/></material>

  <link name="robotiq_base">
    <inertial><origin xyz="0 0 0.05"/><mass value="0.6"/>
      <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.0008" iyz="0" izz="0.0005"/></inertial>
    <visual><origin xyz="0 0 0.004"/><geometry><cylinder radius="0.0375" length="0.008"/></geometry><material name="dark"/></visual>
    <visual><origin xyz="0 0 0.057"/><geometry><box size="0.085 0.06 0.098"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.004"/><geometry><cylinder radius="0.0375" length="0.008"/></geometry></collision>
    <collision><origin xyz="0 0 0.057"/><geometry><box size="0.085 0.06 0.098"/></geometry></collision>
  </link>

  <!-- finger travel q: the pad face sits at x = +-(0.0425 - q) -->
  <joint name="robotiq_left_finger_joint" type="prismatic">
    <parent link="robotiq_base"/><child link="robotiq_left_finger"/>
    <origin xyz="0.0425 0 0" rpy="0 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.0425" effort="120" velocity="0.15"/>
  </joint>
  <link name="robotiq_left_finger">
    <inertial><origin xyz="0.0159 0 0.135"/><mass value="0.08"/>
      <inertia ixx="0.00005" ixy="0" ixz="0" iyy="0.00005" iyz="0" izz="0.00002"/></inertial>
    <visual><origin xyz="0.0159 0 0.1354"/><geometry><box size="0.0318 0.022 0.0788"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0.0179 0 0.1354"/><geometry><box size="0.0278 0.022 0.0788"/></geometry></collision>
  </link>
  <joint name="robotiq_left_pad_joint" type="fixed">
    <parent link="robotiq_left_finger"/><child link="robotiq_left_pad"/>
    <origin xyz="0.002 0 0.156"/>
  </joint>
  <link name="robotiq_left_pad">
    <inertial><mass value="0.01"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
    <visual><geometry><box size="0.004 0.022 0.0375"/></geometry><material name="pad"/></visual>
    <collision><geometry><box size="0.004 0.022 0.0375"/></geometry></collision>
  </link>

  <joint name="robotiq_right_finger_joint" type="prismatic">
    <parent link="robotiq_base"/><child link="robotiq_right_finger"/>
    <origin xyz="-0.0425 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.0425" effort="120" velocity="0.15"/>
  </joint>
  <link name="robotiq_right_finger">
    <inertial><origin xyz="-0.0159 0 0.135"/><mass value="0.08"/>
      <inertia ixx="0.00005" ixy="0" ixz="0" iyy="0.00005" iyz="0" izz="0.00002"/></inertial>
    <visual><origin xyz="-0.0159 0 0.1354"/><geometry><box size="0.0318 0.022 0.0788"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="-0.0179 0 0.1354"/><geometry><box size="0.0278 0.022 0.0788"/></geometry></collision>
  </link>
  <joint name="robotiq_right_pad_joint" type="fixed">
    <parent link="robotiq_right_finger"/><child link="robotiq_right_pad"/>
    <origin xyz="-0.002 0 0.156"/>
  </joint>
  <link name="robotiq_right_pad">
    <inertial><mass value="0.01"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
    <visual><geometry><box size="0.004 0.022 0.0375"/></geometry><material name="pad"/></visual>
    <collision><geometry><box size="0.004 0.022 0.0375"/></geometry></collision>
  </link>

  <!-- the tool centre point, between the pads; IK targets this frame -->
  <joint name="robotiq_pinch_joint" type="fixed">
    <parent link="robotiq_base"/><child link="robotiq_pinch"/>
    <origin xyz="0 0 0.156"/>
  </joint>
  <link name="robotiq_pinch">
    <inertial><mass value="0.001"/><inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/></inertial>
  </link>

  <!-- wrist camera mount (a D435i-sized block on the side facing away from the pads' y) -->
  <joint name="wrist_camera_mount_joint" type="fixed">
    <parent link="robotiq_base"/><child link="wrist_camera"/>
    <origin xyz="0 -0.045 0.06" rpy="0 0 0"/>
  </joint>
  <link name="wrist_camera">
    <inertial><mass value="0.07"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><geometry><box size="0.09 0.025 0.025"/></geometry><material name="camera"/></visual>
    <collision><geometry><box size="0.09 0.025 0.025"/></geometry></collision>
  </link>
</robot>
