<?xml version="1.0"?>
<!-- Generated from the MJCF model by sim_bridge.urdf (dog-urdf); do not edit. -->
<robot name="tiny">
  <link name="base_link" />
  <link name="plate">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <mass value="1.6" />
      <inertia ixx="0.0213866667" ixy="0" ixz="0" iyy="0.00538666667" iyz="0" izz="0.0266666667" />
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.2 0.4 0.02" />
      </geometry>
      <material name="colour0">
        <color rgba="0.1235 0.5 0.5 1" />
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.2 0.4 0.02" />
      </geometry>
    </collision>
  </link>
  <joint name="base_link_to_plate" type="fixed">
    <parent link="base_link" />
    <child link="plate" />
    <origin xyz="0 0 0" rpy="0 0 0" />
  </joint>
  <link name="torso">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 0 0" />
      <mass value="2" />
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.3" />
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.4 0.2 0.1" />
      </geometry>
      <material name="colour2">
        <color rgba="1 0 0 1" />
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.4 0.2 0.1" />
      </geometry>
    </collision>
  </link>
  <joint name="base_link_to_torso" type="fixed">
    <parent link="base_link" />
    <child link="torso" />
    <origin xyz="0 0 0" rpy="0 0 0" />
  </joint>
  <link name="thigh">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0" />
      <mass value="0.5" />
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03" />
    </inertial>
    <visual>
      <origin xyz="0 0 -0.1" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.02" length="0.2" />
      </geometry>
      <material name="colour2">
        <color rgba="1 0 0 1" />
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 -0.1" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.02" length="0.2" />
      </geometry>
    </collision>
  </link>
  <joint name="hip" type="revolute">
    <parent link="torso" />
    <child link="thigh" />
    <origin xyz="0.1 0.05 0" rpy="0 0 1.57079633" />
    <axis xyz="0 1 0" />
    <limit lower="-0.0174532925" upper="0.0174532925" effort="9" velocity="12.5" />
    <dynamics damping="0.5" friction="0.25" />
  </joint>
  <link name="shin">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0" />
      <mass value="0.25" />
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.003" />
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.02" />
      </geometry>
      <material name="colour3">
        <color rgba="0 1 0 1" />
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 -0.2" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.02" />
      </geometry>
    </collision>
  </link>
  <joint name="knee" type="revolute">
    <parent link="thigh" />
    <child link="shin" />
    <origin xyz="0 0 -0.2" rpy="0 0 0" />
    <axis xyz="1 0 0" />
    <limit lower="-3.14159265" upper="3.14159265" effort="0" velocity="12.5" />
    <dynamics damping="0" friction="0" />
  </joint>
  <link name="sensor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <mass value="0.125" />
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0003" />
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.01" length="0.04" />
      </geometry>
      <material name="colour4">
        <color rgba="0.5 0.5 0.5 1" />
      </material>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <cylinder radius="0.01" length="0.04" />
      </geometry>
    </collision>
  </link>
  <joint name="shin_to_sensor" type="fixed">
    <parent link="shin" />
    <child link="sensor" />
    <origin xyz="0 0 -0.1" rpy="0 0 0" />
  </joint>
  <link name="imu_link" />
  <joint name="imu_link_joint" type="fixed">
    <parent link="torso" />
    <child link="imu_link" />
    <origin xyz="0 0 0.02" rpy="0 0 0" />
  </joint>
  <link name="fl_toe" />
  <joint name="fl_toe_joint" type="fixed">
    <parent link="shin" />
    <child link="fl_toe" />
    <origin xyz="0 0 -0.2" rpy="0 0 0" />
  </joint>
</robot>
