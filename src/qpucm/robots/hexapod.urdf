<?xml version="1.0"?>
<!--
  PI SpaceFAB SF-3000 BS, the paper's parallel (hexapod-like) robot, as a serial-equivalent
  6-DoF model for kinematics: three prismatic joints along x, y, z, then three revolute joints
  about x, y, z (all axes are those of the base frame at q = 0), their common origin at the
  platform centre, then the fixed "tool_mount" link (the end-effector frame R_e, aligned with
  the platform axes, at the platform centre). The base frame is the platform centre at home
  (q = 0).

  Travel (data sheet, total ranges, centred): x 50 mm, y 100 mm, z 12.7 mm, and 10 deg about
  each axis, hence the limits +-25, +-50, +-6.35 mm and +-5 deg (0.08726646259971647 rad).

  Velocity limits: 10 mm/s on translations and 0.1 rad/s on rotations. These are OUR CHOICE,
  not data-sheet figures (the data sheet we have gives none).

  Masses and inertias are small placeholders: this model is for kinematics only. Units are SI.
-->
<robot name="hexapod">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>

  <link name="tx_link">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <link name="ty_link">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <link name="tz_link">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <link name="rx_link">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <link name="ry_link">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <link name="platform">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <link name="tool_mount"/>

  <!-- translations: total travel 50 / 100 / 12.7 mm, centred -->
  <joint name="tx" type="prismatic">
    <parent link="base_link"/>
    <child link="tx_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.025" upper="0.025" velocity="0.01" effort="100"/>
  </joint>
  <joint name="ty" type="prismatic">
    <parent link="tx_link"/>
    <child link="ty_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.05" upper="0.05" velocity="0.01" effort="100"/>
  </joint>
  <joint name="tz" type="prismatic">
    <parent link="ty_link"/>
    <child link="tz_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.00635" upper="0.00635" velocity="0.01" effort="100"/>
  </joint>

  <!-- rotations about the platform centre: total 10 deg each, centred (+-5 deg) -->
  <joint name="rx" type="revolute">
    <parent link="tz_link"/>
    <child link="rx_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.08726646259971647" upper="0.08726646259971647" velocity="0.1" effort="10"/>
  </joint>
  <joint name="ry" type="revolute">
    <parent link="rx_link"/>
    <child link="ry_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.08726646259971647" upper="0.08726646259971647" velocity="0.1" effort="10"/>
  </joint>
  <joint name="rz" type="revolute">
    <parent link="ry_link"/>
    <child link="platform"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.08726646259971647" upper="0.08726646259971647" velocity="0.1" effort="10"/>
  </joint>

  <!-- R_e: where the tool is mounted, aligned with the platform axes, at its centre -->
  <joint name="tool_mount_joint" type="fixed">
    <parent link="platform"/>
    <child link="tool_mount"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
