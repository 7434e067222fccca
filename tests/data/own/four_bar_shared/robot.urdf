<?xml version="1.0"?>
<!-- The four-bar with joints named as their child links, and a tool the YAML locks.
     Written by tests/data/own/generate.py; SI units. -->
<robot name="four_bar_shared">
  <link name="ground">
    <inertial>
      <origin xyz="0.2 0 -0.01" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.5 0.04 0.02"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.2 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.5 0.04 0.02"/></geometry>
    </collision>
  </link>
  <joint name="crank" type="revolute">
    <parent link="ground"/>
    <child link="crank"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="100" velocity="10"/>
  </joint>
  <link name="crank">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.0000064" ixy="0" ixz="0" iyy="0.000169866667" iyz="0" izz="0.000169866667"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.570796326795 0"/>
      <geometry><cylinder radius="0.008" length="0.1"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.05 0 0" rpy="0 1.570796326795 0"/>
      <geometry><cylinder radius="0.008" length="0.1"/></geometry>
    </collision>
  </link>
  <joint name="coupler" type="revolute">
    <parent link="crank"/>
    <child link="coupler"/>
    <origin xyz="0.1 0 0.01" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318530718" upper="6.28318530718" effort="100" velocity="10"/>
  </joint>
  <link name="coupler">
    <inertial>
      <origin xyz="0.175 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000016" ixy="0" ixz="0" iyy="0.005112166667" iyz="0" izz="0.005112166667"/>
    </inertial>
    <visual>
      <origin xyz="0.175 0 0" rpy="0 1.570796326795 0"/>
      <geometry><cylinder radius="0.008" length="0.35"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.175 0 0" rpy="0 1.570796326795 0"/>
      <geometry><cylinder radius="0.008" length="0.35"/></geometry>
    </collision>
  </link>
  <joint name="coupler_tip" type="fixed">
    <parent link="coupler"/>
    <child link="coupler_tip"/>
    <origin xyz="0.35 0 0" rpy="0 0 0"/>
  </joint>
  <link name="coupler_tip">
  </link>
  <joint name="tool" type="revolute">
    <parent link="coupler"/>
    <child link="tool"/>
    <origin xyz="0.116666666667 0.02 0" rpy="0.3 -0.2 0.5"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.28318530718" upper="6.28318530718" effort="100" velocity="10"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0.01 0.02 0.03" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0004"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <joint name="rocker" type="revolute">
    <parent link="ground"/>
    <child link="rocker"/>
    <origin xyz="0.4 0 0.01" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318530718" upper="6.28318530718" effort="100" velocity="10"/>
  </joint>
  <link name="rocker">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0000128" ixy="0" ixz="0" iyy="0.0030064" iyz="0" izz="0.0030064"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.570796326795 0"/>
      <geometry><cylinder radius="0.008" length="0.3"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.15 0 0" rpy="0 1.570796326795 0"/>
      <geometry><cylinder radius="0.008" length="0.3"/></geometry>
    </collision>
  </link>
  <joint name="pin" type="revolute">
    <parent link="rocker"/>
    <child link="pin"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318530718" upper="6.28318530718" effort="100" velocity="10"/>
  </joint>
  <link name="pin">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="0.0000001" ixy="0" ixz="0" iyy="0.0000001" iyz="0" izz="0.0000001"/>
    </inertial>
  </link>
</robot>
