<?xml version="1.0"?>
<robot name="crb15000_5_95">
  <link name="base_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/base_link.stl"/></geometry><material name="base_link_color"><color rgba="0.85 0.87 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/base_link.stl"/></geometry></collision>
  </link>
  <link name="link_1">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/link_1.stl"/></geometry><material name="link_1_color"><color rgba="0.85 0.87 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/link_1.stl"/></geometry></collision>
  </link>
  <link name="link_2">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/link_2.stl"/></geometry><material name="link_2_color"><color rgba="0.85 0.87 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/link_2.stl"/></geometry></collision>
  </link>
  <link name="link_3">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/link_3.stl"/></geometry><material name="link_3_color"><color rgba="0.85 0.87 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/link_3.stl"/></geometry></collision>
  </link>
  <link name="link_4">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/link_4.stl"/></geometry><material name="link_4_color"><color rgba="0.85 0.87 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/link_4.stl"/></geometry></collision>
  </link>
  <link name="link_5">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/link_5.stl"/></geometry><material name="link_5_color"><color rgba="0.85 0.87 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/link_5.stl"/></geometry></collision>
  </link>
  <link name="link_6">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/link_6.stl"/></geometry><material name="link_6_color"><color rgba="0.85 0.87 0.9 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/link_6.stl"/></geometry></collision>
  </link>
  <link name="base"/>
  <link name="flange"/>
  <link name="tool0"/>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0.0 0.0 0.265" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="0.0" velocity="2.181661564992912"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="0.0" velocity="2.181661564992912"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.0 0.0 0.444" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-3.9269908169872414" upper="1.4835298641951802" effort="0.0" velocity="2.443460952792061"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.0 0.0 0.11" rpy="0.0 0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="0.0" velocity="3.490658503988659"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.47 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="0.0" velocity="3.490658503988659"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.101 0.0 0.08" rpy="0.0 0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="0.0" velocity="3.490658503988659"/>
  </joint>
  <joint name="base_link-base" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <joint name="joint_6-flange" type="fixed">
    <parent link="link_6"/>
    <child link="flange"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 1.570796327 0.0"/>
  </joint>
</robot>
