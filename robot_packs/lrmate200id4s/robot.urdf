<?xml version="1.0"?>
<robot name="fanuc_lrmate200id4s">
  <link name="base_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/base_link.stl"/></geometry><material name="base_link_color"><color rgba="0.95 0.8 0.1 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/base_link.stl"/></geometry></collision>
  </link>
  <link name="link_1">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/link_1.stl"/></geometry><material name="link_1_color"><color rgba="0.95 0.8 0.1 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/link_1.stl"/></geometry></collision>
  </link>
  <link name="link_2">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/link_2.stl"/></geometry><material name="link_2_color"><color rgba="0.95 0.8 0.1 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/link_2.stl"/></geometry></collision>
  </link>
  <link name="link_3">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/link_3.stl"/></geometry><material name="link_3_color"><color rgba="0.95 0.8 0.1 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/link_3.stl"/></geometry></collision>
  </link>
  <link name="link_4">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/link_4.stl"/></geometry><material name="link_4_color"><color rgba="0.95 0.8 0.1 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/link_4.stl"/></geometry></collision>
  </link>
  <link name="link_5">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/link_5.stl"/></geometry><material name="link_5_color"><color rgba="0.95 0.8 0.1 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/link_5.stl"/></geometry></collision>
  </link>
  <link name="link_6">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/link_6.stl"/></geometry><material name="link_6_color"><color rgba="0.95 0.8 0.1 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/link_6.stl"/></geometry></collision>
  </link>
  <link name="base"/>
  <link name="flange"/>
  <link name="tool0"/>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0.0 0.0 0.33" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="0.0" velocity="8.028514559173916"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-1.9198621771937625" upper="2.0943951023931953" effort="0.0" velocity="8.028514559173916"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.0 0.0 0.26" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-1.2042771838760873" upper="3.5779249665883754" effort="0.0" velocity="9.075712110370514"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.0 0.0 0.02" rpy="0.0 0.0 0.0"/>
    <axis xyz="-1.0 0.0 0.0"/>
    <limit lower="-3.3161255787892263" upper="3.3161255787892263" effort="0.0" velocity="9.773843811168245"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.29 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="0.0" velocity="9.773843811168245"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.07 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="-1.0 0.0 0.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="0.0" velocity="15.707963267948966"/>
  </joint>
  <joint name="base_link-base" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0.0 0.0 0.33" rpy="0.0 0.0 0.0"/>
  </joint>
  <joint name="link_6-flange" type="fixed">
    <parent link="link_6"/>
    <child link="flange"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0.0 0.0 0.0" rpy="3.141592654 -1.570796327 0.0"/>
  </joint>
</robot>
