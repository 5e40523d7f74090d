<?xml version="1.0"?>
<robot name="crx10ia">
  <link name="base_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/base_link.stl"/></geometry><material name="base_link_color"><color rgba="0.92 0.92 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/base_link.stl"/></geometry></collision>
  </link>
  <link name="J1_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/J1_link.stl"/></geometry><material name="J1_link_color"><color rgba="0.92 0.92 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/J1_link.stl"/></geometry></collision>
  </link>
  <link name="J2_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/J2_link.stl"/></geometry><material name="J2_link_color"><color rgba="0.92 0.92 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/J2_link.stl"/></geometry></collision>
  </link>
  <link name="J3_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/J3_link.stl"/></geometry><material name="J3_link_color"><color rgba="0.92 0.92 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/J3_link.stl"/></geometry></collision>
  </link>
  <link name="J4_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/J4_link.stl"/></geometry><material name="J4_link_color"><color rgba="0.92 0.92 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/J4_link.stl"/></geometry></collision>
  </link>
  <link name="J5_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/J5_link.stl"/></geometry><material name="J5_link_color"><color rgba="0.92 0.92 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/J5_link.stl"/></geometry></collision>
  </link>
  <link name="J6_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/J6_link.stl"/></geometry><material name="J6_link_color"><color rgba="0.92 0.92 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/J6_link.stl"/></geometry></collision>
  </link>
  <link name="wbase"/>
  <link name="flange"/>
  <link name="fanuc_flange"/>
  <link name="tool0"/>
  <joint name="J1" type="revolute">
    <parent link="base_link"/>
    <child link="J1_link"/>
    <origin xyz="0.0 0.0 0.245" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-3.3161255787892263" upper="3.3161255787892263" effort="400.0" velocity="2.0943951023931953"/>
  </joint>
  <joint name="J2" type="revolute">
    <parent link="J1_link"/>
    <child link="J2_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-3.139847324337799" upper="3.139847324337799" effort="400.0" velocity="2.0943951023931953"/>
  </joint>
  <joint name="J3" type="revolute">
    <parent link="J2_link"/>
    <child link="J3_link"/>
    <origin xyz="0.0 0.0 0.54" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-1.239183768915974" upper="4.380776422505767" effort="200.0" velocity="3.141592653589793"/>
  </joint>
  <joint name="J4" type="revolute">
    <parent link="J3_link"/>
    <child link="J4_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="-1.0 0.0 0.0"/>
    <limit lower="-3.3161255787892263" upper="3.3161255787892263" effort="60.0" velocity="3.141592653589793"/>
  </joint>
  <joint name="J5" type="revolute">
    <parent link="J4_link"/>
    <child link="J5_link"/>
    <origin xyz="0.54 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-3.139847324337799" upper="3.139847324337799" effort="60.0" velocity="3.141592653589793"/>
  </joint>
  <joint name="J6" type="revolute">
    <parent link="J5_link"/>
    <child link="J6_link"/>
    <origin xyz="0.0 -0.15 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="-1.0 0.0 0.0"/>
    <limit lower="-3.9269908169872414" upper="3.9269908169872414" effort="60.0" velocity="3.141592653589793"/>
  </joint>
  <joint name="base_link-wbase" type="fixed">
    <parent link="base_link"/>
    <child link="wbase"/>
    <origin xyz="0.0 0.0 0.245" rpy="0.0 0.0 0.0"/>
  </joint>
  <joint name="J6-flange" type="fixed">
    <parent link="J6_link"/>
    <child link="flange"/>
    <origin xyz="0.16 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <joint name="flange-fanuc_flange" type="fixed">
    <parent link="flange"/>
    <child link="fanuc_flange"/>
    <origin xyz="0.0 0.0 0.0" rpy="3.141592654 -1.570796327 0.0"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0.0 0.0 0.0" rpy="3.141592654 -1.570796327 0.0"/>
  </joint>
</robot>
