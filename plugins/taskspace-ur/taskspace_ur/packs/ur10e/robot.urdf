<?xml version="1.0"?>
<robot name="ur10e">
  <link name="base_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/base_link.stl"/></geometry><material name="base_link_color"><color rgba="0.72 0.76 0.82 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/base_link.stl"/></geometry></collision>
  </link>
  <link name="shoulder_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/shoulder_link.stl"/></geometry><material name="shoulder_link_color"><color rgba="0.72 0.76 0.82 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/shoulder_link.stl"/></geometry></collision>
  </link>
  <link name="upper_arm_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/upper_arm_link.stl"/></geometry><material name="upper_arm_link_color"><color rgba="0.72 0.76 0.82 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/upper_arm_link.stl"/></geometry></collision>
  </link>
  <link name="forearm_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/forearm_link.stl"/></geometry><material name="forearm_link_color"><color rgba="0.72 0.76 0.82 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/forearm_link.stl"/></geometry></collision>
  </link>
  <link name="wrist_1_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/wrist_1_link.stl"/></geometry><material name="wrist_1_link_color"><color rgba="0.72 0.76 0.82 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/wrist_1_link.stl"/></geometry></collision>
  </link>
  <link name="wrist_2_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/wrist_2_link.stl"/></geometry><material name="wrist_2_link_color"><color rgba="0.72 0.76 0.82 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/wrist_2_link.stl"/></geometry></collision>
  </link>
  <link name="wrist_3_link">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="meshes/wrist_3_link.stl"/></geometry><material name="wrist_3_link_color"><color rgba="0.72 0.76 0.82 1.0"/></material></visual>
    <collision><geometry><mesh filename="meshes/wrist_3_link.stl"/></geometry></collision>
  </link>
  <link name="tool0"/>
  <link name="flange"/>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0.0 0.0 0.1807" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="0.0" velocity="2.0943951023931953"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.570796327 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="0.0" velocity="2.0943951023931953"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.6127 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="0.0" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.57155 0.0 0.17415" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="0.0" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0.0 -0.11985 -2.5e-11" rpy="1.570796327 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="0.0" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0.0 0.11655 -2.4e-11" rpy="-1.570796327 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="0.0" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_3_link-tool0" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <joint name="tool0-flange" type="fixed">
    <parent link="tool0"/>
    <child link="flange"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>
</robot>
