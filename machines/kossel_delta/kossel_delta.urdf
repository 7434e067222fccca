<?xml version="1.0"?>
<!-- Kossel-type linear delta: three vertical carriages, each arm pair as one rod with a
     universal joint at each end (outer axes tangential): the effector only translates.
     Written by machines/generate.py; SI units (m, rad, kg). -->
<robot name="kossel_delta">
  <link name="base_link">
  </link>
  <joint name="frame_fixed" type="fixed">
    <parent link="base_link"/>
    <child link="frame"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="frame">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.21666666666666667" ixy="0" ixz="0" iyy="0.21666666666666667" iyz="0" izz="0.13333333333333336"/>
    </inertial>
    <visual>
      <origin xyz="1.0409497792752501e-17 0.16999999999999998 0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.01" length="0.6"/></geometry>
    </visual>
    <visual>
      <origin xyz="-0.14722431864335456 -0.085 0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.01" length="0.6"/></geometry>
    </visual>
    <visual>
      <origin xyz="0.1472243186433545 -0.08500000000000006 0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.01" length="0.6"/></geometry>
    </visual>
  </link>
  <joint name="carriage1" type="prismatic">
    <parent link="frame"/>
    <child link="carriage1_link"/>
    <origin xyz="9.184850993605149e-18 0.15 0.2193171219946131" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.15" upper="0.15" effort="1000" velocity="10"/>
  </joint>
  <link name="carriage1_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="2.0833333333333333e-05" ixy="0" ixz="0" iyy="2.0833333333333333e-05" iyz="0" izz="2.666666666666667e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.03"/></geometry>
    </visual>
  </link>
  <joint name="arm1_top_a" type="revolute">
    <parent link="carriage1_link"/>
    <child link="arm1_top_cross"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 6.123233995736766e-17 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="arm1_top_cross">
  </link>
  <joint name="arm1_top_b" type="revolute">
    <parent link="arm1_top_cross"/>
    <child link="arm1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-5.37172022897825e-17 -0.8772684879784524 0.48"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="arm1">
    <inertial>
      <origin xyz="-3.673940397442059e-18 -0.06 -0.10965856099730655" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="0.00015631749999999998" ixy="-2.203411953114218e-21" ixz="-4.027049734379497e-21" iyy="0.000120333052" iyz="-6.576671309937341e-05" izz="3.611944799999998e-05"/>
    </inertial>
    <visual>
      <origin xyz="-3.673940397442059e-18 -0.06 -0.10965856099730655" rpy="0 2.640937941185205 -1.5707963267948968"/>
      <geometry><cylinder radius="0.003" length="0.25"/></geometry>
    </visual>
  </link>
  <joint name="arm1_bottom_b" type="revolute">
    <parent link="arm1"/>
    <child link="arm1_bottom_cross"/>
    <origin xyz="-7.347880794884118e-18 -0.12 -0.2193171219946131" rpy="0 0 0"/>
    <axis xyz="-5.37172022897825e-17 -0.8772684879784524 0.48"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="arm1_bottom_cross">
  </link>
  <joint name="arm1_bottom_a" type="revolute">
    <parent link="arm1_bottom_cross"/>
    <child link="effector_mount"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 6.123233995736766e-17 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="effector_mount">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.002"/>
      <inertia ixx="3.3333333333333334e-08" ixy="0" ixz="0" iyy="3.3333333333333334e-08" iyz="0" izz="3.3333333333333334e-08"/>
    </inertial>
  </link>
  <joint name="effector_fixed" type="fixed">
    <parent link="effector_mount"/>
    <child link="effector"/>
    <origin xyz="-1.8369701987210296e-18 -0.03 0" rpy="0 0 0"/>
  </joint>
  <link name="effector">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="8.08e-05" ixy="0" ixz="0" iyy="8.08e-05" iyz="0" izz="0.00016"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.008"/></geometry>
    </visual>
  </link>
  <joint name="carriage2" type="prismatic">
    <parent link="frame"/>
    <child link="carriage2_link"/>
    <origin xyz="-0.12990381056766578 -0.07500000000000001 0.2193171219946131" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.15" upper="0.15" effort="1000" velocity="10"/>
  </joint>
  <link name="carriage2_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="2.0833333333333333e-05" ixy="0" ixz="0" iyy="2.0833333333333333e-05" iyz="0" izz="2.666666666666667e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.03"/></geometry>
    </visual>
  </link>
  <joint name="arm2_top_a" type="revolute">
    <parent link="carriage2_link"/>
    <child link="arm2_top_cross"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0.5000000000000001 -0.8660254037844386 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="arm2_top_cross">
  </link>
  <joint name="arm2_top_b" type="revolute">
    <parent link="arm2_top_cross"/>
    <child link="arm2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0.7597367965289031 0.4386342439892263 0.48"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="arm2">
    <inertial>
      <origin xyz="0.05196152422706631 0.030000000000000006 -0.10965856099730655" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="0.000129329164" ixy="-1.558172305458007e-05" ixz="5.695564426746019e-05" iyy="0.00014732138799999998" iyz="3.288335654968671e-05" izz="3.611944799999998e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.05196152422706631 0.030000000000000006 -0.10965856099730655" rpy="0 2.640937941185205 0.523598775598299"/>
      <geometry><cylinder radius="0.003" length="0.25"/></geometry>
    </visual>
  </link>
  <joint name="arm2_bottom_b" type="revolute">
    <parent link="arm2"/>
    <child link="arm2_bottom_cross"/>
    <origin xyz="0.10392304845413262 0.06000000000000001 -0.2193171219946131" rpy="0 0 0"/>
    <axis xyz="0.7597367965289031 0.4386342439892263 0.48"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="arm2_bottom_cross">
  </link>
  <joint name="arm2_bottom_a" type="revolute">
    <parent link="arm2_bottom_cross"/>
    <child link="arm2_tip"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0.5000000000000001 -0.8660254037844386 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="arm2_tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.002"/>
      <inertia ixx="3.3333333333333334e-08" ixy="0" ixz="0" iyy="3.3333333333333334e-08" iyz="0" izz="3.3333333333333334e-08"/>
    </inertial>
  </link>
  <joint name="carriage3" type="prismatic">
    <parent link="frame"/>
    <child link="carriage3_link"/>
    <origin xyz="0.12990381056766576 -0.07500000000000007 0.2193171219946131" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.15" upper="0.15" effort="1000" velocity="10"/>
  </joint>
  <link name="carriage3_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="2.0833333333333333e-05" ixy="0" ixz="0" iyy="2.0833333333333333e-05" iyz="0" izz="2.666666666666667e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.03"/></geometry>
    </visual>
  </link>
  <joint name="arm3_top_a" type="revolute">
    <parent link="carriage3_link"/>
    <child link="arm3_top_cross"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0.5000000000000004 0.8660254037844384 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="arm3_top_cross">
  </link>
  <joint name="arm3_top_b" type="revolute">
    <parent link="arm3_top_cross"/>
    <child link="arm3"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-0.7597367965289029 0.43863424398922657 0.48000000000000004"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="arm3">
    <inertial>
      <origin xyz="-0.051961524227066305 0.030000000000000027 -0.10965856099730655" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="0.00012932916400000002" ixy="1.5581723054580075e-05" ixz="-5.695564426746018e-05" iyy="0.00014732138799999995" iyz="3.288335654968674e-05" izz="3.611944799999998e-05"/>
    </inertial>
    <visual>
      <origin xyz="-0.051961524227066305 0.030000000000000027 -0.10965856099730655" rpy="0 2.640937941185205 2.617993877991494"/>
      <geometry><cylinder radius="0.003" length="0.25"/></geometry>
    </visual>
  </link>
  <joint name="arm3_bottom_b" type="revolute">
    <parent link="arm3"/>
    <child link="arm3_bottom_cross"/>
    <origin xyz="-0.10392304845413261 0.06000000000000005 -0.2193171219946131" rpy="0 0 0"/>
    <axis xyz="-0.7597367965289029 0.43863424398922657 0.48000000000000004"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="arm3_bottom_cross">
  </link>
  <joint name="arm3_bottom_a" type="revolute">
    <parent link="arm3_bottom_cross"/>
    <child link="arm3_tip"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0.5000000000000004 0.8660254037844384 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="arm3_tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.002"/>
      <inertia ixx="3.3333333333333334e-08" ixy="0" ixz="0" iyy="3.3333333333333334e-08" iyz="0" izz="3.3333333333333334e-08"/>
    </inertial>
  </link>
  <joint name="effector_joint2_fixed" type="fixed">
    <parent link="effector"/>
    <child link="effector_joint2"/>
    <origin xyz="-0.025980762113533156 -0.015000000000000003 0" rpy="0 0 0"/>
  </joint>
  <link name="effector_joint2">
  </link>
  <joint name="effector_joint3_fixed" type="fixed">
    <parent link="effector"/>
    <child link="effector_joint3"/>
    <origin xyz="0.02598076211353315 -0.015000000000000013 0" rpy="0 0 0"/>
  </joint>
  <link name="effector_joint3">
  </link>
</robot>
