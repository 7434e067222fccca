<?xml version="1.0"?>
<!-- Planar five-bar: two motors on the base, proximal and distal links, the two distal
     links pinned at the effector (cut there: a '3d' closure in the plane).
     Written by machines/generate.py; SI units (m, rad, kg). -->
<robot name="five_bar">
  <link name="base_link">
  </link>
  <joint name="base_fixed" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.00048333333333333344" ixy="0" ixz="0" iyy="0.006733333333333334" iyz="0" izz="0.007083333333333335"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.2 0.05 0.02"/></geometry>
    </visual>
  </link>
  <joint name="motor1" type="revolute">
    <parent link="base"/>
    <child link="proximal1"/>
    <origin xyz="-0.06 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="proximal1">
    <inertial>
      <origin xyz="-0.05253030442576945 0.05353099211611893 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="0.00011623249579098775" ixy="0.00011194006861500963" ixz="0" iyy="0.0001120075042090122" iyz="0" izz="0.00022608"/>
    </inertial>
    <visual>
      <origin xyz="-0.05253030442576945 0.05353099211611893 0" rpy="0 1.5707963267948966 2.3467597762003525"/>
      <geometry><cylinder radius="0.006" length="0.15"/></geometry>
    </visual>
  </link>
  <joint name="elbow1" type="revolute">
    <parent link="proximal1"/>
    <child link="distal1"/>
    <origin xyz="-0.1050606088515389 0.10706198423223787 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="distal1">
    <inertial>
      <origin xyz="0.08253030442576945 0.05646900788388107 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00010780464098303564" ixy="-0.00015492737731224762" ixz="0" iyy="0.00022822869235029772" iyz="0" izz="0.0003342333333333334"/>
    </inertial>
    <visual>
      <origin xyz="0.08253030442576945 0.05646900788388107 0.01" rpy="0 1.5707963267948966 0.6000576812417395"/>
      <geometry><cylinder radius="0.006" length="0.2"/></geometry>
    </visual>
  </link>
  <joint name="motor2" type="revolute">
    <parent link="base"/>
    <child link="proximal2"/>
    <origin xyz="0.06 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="proximal2">
    <inertial>
      <origin xyz="0.05253030442576945 0.05353099211611893 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="0.00011623249579098775" ixy="-0.00011194006861500963" ixz="0" iyy="0.0001120075042090122" iyz="0" izz="0.00022608"/>
    </inertial>
    <visual>
      <origin xyz="0.05253030442576945 0.05353099211611893 0" rpy="0 1.5707963267948966 0.7948328773894405"/>
      <geometry><cylinder radius="0.006" length="0.15"/></geometry>
    </visual>
  </link>
  <joint name="elbow2" type="revolute">
    <parent link="proximal2"/>
    <child link="distal2"/>
    <origin xyz="0.1050606088515389 0.10706198423223787 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="distal2">
    <inertial>
      <origin xyz="-0.08253030442576945 0.05646900788388107 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00010780464098303564" ixy="0.00015492737731224762" ixz="0" iyy="0.00022822869235029772" iyz="0" izz="0.0003342333333333334"/>
    </inertial>
    <visual>
      <origin xyz="-0.08253030442576945 0.05646900788388107 0.02" rpy="0 1.5707963267948966 2.5415349723480536"/>
      <geometry><cylinder radius="0.006" length="0.2"/></geometry>
    </visual>
  </link>
  <joint name="effector_fixed" type="fixed">
    <parent link="distal1"/>
    <child link="effector"/>
    <origin xyz="0.1650606088515389 0.11293801576776213 0" rpy="0 0 0"/>
  </joint>
  <link name="effector">
  </link>
  <joint name="tip2_fixed" type="fixed">
    <parent link="distal2"/>
    <child link="tip2"/>
    <origin xyz="-0.1650606088515389 0.11293801576776213 0" rpy="0 0 0"/>
  </joint>
  <link name="tip2">
  </link>
</robot>
