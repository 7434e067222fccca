<?xml version="1.0"?>
<!-- Gough-Stewart hexapod: six UPS legs (U at the base, prismatic actuator, ball at the
     platform); leg 1's ball is written as a revolute that the YAML makes SPHERICAL.
     Written by machines/generate.py; SI units (m, rad, kg). -->
<robot name="hexapod">
  <link name="base_link">
  </link>
  <joint name="base_fixed" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="base">
    <inertial>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.20866666666666667" ixy="0" ixz="0" iyy="0.20866666666666667" iyz="0" izz="0.4166666666666667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.23" length="0.02"/></geometry>
    </visual>
  </link>
  <joint name="u1_a" type="revolute">
    <parent link="base"/>
    <child link="u1_cross"/>
    <origin xyz="0.1969615506024416 -0.034729635533386066 0" rpy="0 0 0"/>
    <axis xyz="0.43076345038294644 -0.9024648745597686 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="u1_cross">
  </link>
  <joint name="u1_b" type="revolute">
    <parent link="u1_cross"/>
    <child link="cylinder1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0.7970271323863534 0.3804360338822615 0.46905881759532175"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="cylinder1">
    <inertial>
      <origin xyz="-0.0269610834240128 -0.01286903196920054 0.05625" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0007439383549584443" ixy="-6.373473046844101e-05" ixz="0.0002785818387451346" iyy="0.0008470431156199061" iyz="0.00013297234879132376" izz="0.00029624833071000326"/>
    </inertial>
    <visual>
      <origin xyz="-0.0269610834240128 -0.01286903196920054 0.05625" rpy="0 0.4882247857805304 -2.6962540859538637"/>
      <geometry><cylinder radius="0.020999999999999998" length="0.12738248707292354"/></geometry>
    </visual>
  </link>
  <joint name="leg1" type="prismatic">
    <parent link="cylinder1"/>
    <child link="rod1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-0.4233091069823154 -0.20205339469990588 0.8831669296549088"/>
    <limit lower="-0.08" upper="0.08" effort="1000" velocity="10"/>
  </joint>
  <link name="rod1">
    <inertial>
      <origin xyz="-0.08687460214404123 -0.04146688078964618 0.18124999999999997" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0005172946593299154" ixy="-5.038694562236887e-05" ixz="0.0002202392299624011" iyy="0.000598806480760287" iyz="0.00010512432481603909" izz="0.0001633630942054198"/>
    </inertial>
    <visual>
      <origin xyz="-0.08687460214404125 -0.04146688078964618 0.18125" rpy="0 0.48822478578053063 -2.6962540859538637"/>
      <geometry><cylinder radius="0.015" length="0.15568970642246213"/></geometry>
    </visual>
  </link>
  <joint name="s1" type="revolute">
    <parent link="rod1"/>
    <child link="platform_mount"/>
    <origin xyz="-0.11982703744005689 -0.05719569764089129 0.25" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="platform_mount">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1.6666666666666667e-08" ixy="0" ixz="0" iyy="1.6666666666666667e-08" iyz="0" izz="1.6666666666666667e-08"/>
    </inertial>
  </link>
  <joint name="platform_fixed" type="fixed">
    <parent link="platform_mount"/>
    <child link="platform"/>
    <origin xyz="-0.07713451316238472 0.09192533317427735 0" rpy="0 0 0"/>
  </joint>
  <link name="platform">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.014700000000000001" ixy="0" ixz="0" iyy="0.014700000000000001" iyz="0" izz="0.029400000000000003"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.14" length="0.012"/></geometry>
    </visual>
  </link>
  <joint name="u2_a" type="revolute">
    <parent link="base"/>
    <child link="u2_cross"/>
    <origin xyz="0.1969615506024416 0.034729635533386066 0" rpy="0 0 0"/>
    <axis xyz="-0.43076345038294644 -0.9024648745597686 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="u2_cross">
  </link>
  <joint name="u2_b" type="revolute">
    <parent link="u2_cross"/>
    <child link="cylinder2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0.7970271323863534 -0.3804360338822615 0.46905881759532175"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="cylinder2">
    <inertial>
      <origin xyz="-0.0269610834240128 0.01286903196920054 0.05625" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0007439383549584443" ixy="6.373473046844101e-05" ixz="0.0002785818387451346" iyy="0.0008470431156199061" iyz="-0.00013297234879132376" izz="0.00029624833071000326"/>
    </inertial>
    <visual>
      <origin xyz="-0.0269610834240128 0.01286903196920054 0.05625" rpy="0 0.4882247857805304 2.6962540859538637"/>
      <geometry><cylinder radius="0.020999999999999998" length="0.12738248707292354"/></geometry>
    </visual>
  </link>
  <joint name="leg2" type="prismatic">
    <parent link="cylinder2"/>
    <child link="rod2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-0.4233091069823154 0.20205339469990588 0.8831669296549088"/>
    <limit lower="-0.08" upper="0.08" effort="1000" velocity="10"/>
  </joint>
  <link name="rod2">
    <inertial>
      <origin xyz="-0.08687460214404123 0.04146688078964618 0.18124999999999997" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0005172946593299154" ixy="5.038694562236887e-05" ixz="0.0002202392299624011" iyy="0.000598806480760287" iyz="-0.00010512432481603909" izz="0.0001633630942054198"/>
    </inertial>
    <visual>
      <origin xyz="-0.08687460214404125 0.04146688078964618 0.18125" rpy="0 0.48822478578053063 2.6962540859538637"/>
      <geometry><cylinder radius="0.015" length="0.15568970642246213"/></geometry>
    </visual>
  </link>
  <joint name="tip2_fixed" type="fixed">
    <parent link="rod2"/>
    <child link="tip2"/>
    <origin xyz="-0.11982703744005689 0.05719569764089129 0.25" rpy="0 0 0"/>
  </joint>
  <link name="tip2">
  </link>
  <joint name="u3_a" type="revolute">
    <parent link="base"/>
    <child link="u3_cross"/>
    <origin xyz="-0.06840402866513375 0.1879385241571817 0" rpy="0 0 0"/>
    <axis xyz="0.5661757822004234 0.8242845283333534 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="u3_cross">
  </link>
  <joint name="u3_b" type="revolute">
    <parent link="u3_cross"/>
    <child link="cylinder3"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-0.7279808360502122 0.5000277272109143 0.46905881759532186"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="cylinder3">
    <inertial>
      <origin xyz="0.024625450319448152 -0.016914467174146363 0.05625" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0007660710297655168" ixy="7.651303622619078e-05" ixz="-0.0002544483514267389" iyy="0.0008249104408128338" iyz="0.00017477277499060488" izz="0.0002962483307100033"/>
    </inertial>
    <visual>
      <origin xyz="0.024625450319448152 -0.016914467174146363 0.05625" rpy="0 0.48822478578053086 -0.6018589835606682"/>
      <geometry><cylinder radius="0.020999999999999998" length="0.12738248707292357"/></geometry>
    </visual>
  </link>
  <joint name="leg3" type="prismatic">
    <parent link="cylinder3"/>
    <child link="rod3"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0.38663792622216037 -0.26556974295003705 0.8831669296549088"/>
    <limit lower="-0.08" upper="0.08" effort="1000" velocity="10"/>
  </joint>
  <link name="rod3">
    <inertial>
      <origin xyz="0.07934867325155515 -0.054502172005582716 0.18125" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0005347921504746177" ixy="6.048912684490586e-05" ixz="-0.00020115995082757744" iyy="0.000581308989615585" iyz="0.00013817060564934284" izz="0.00016336309420541986"/>
    </inertial>
    <visual>
      <origin xyz="0.07934867325155515 -0.054502172005582716 0.18125" rpy="0 0.48822478578053063 -0.6018589835606681"/>
      <geometry><cylinder radius="0.015" length="0.15568970642246213"/></geometry>
    </visual>
  </link>
  <joint name="tip3_fixed" type="fixed">
    <parent link="rod3"/>
    <child link="tip3"/>
    <origin xyz="0.10944644586421401 -0.07517540966287271 0.25" rpy="0 0 0"/>
  </joint>
  <link name="tip3">
  </link>
  <joint name="u4_a" type="revolute">
    <parent link="base"/>
    <child link="u4_cross"/>
    <origin xyz="-0.12855752193730788 0.1532088886237956 0" rpy="0 0 0"/>
    <axis xyz="0.9969392325833696 0.07818034622641527 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="u4_cross">
  </link>
  <joint name="u4_b" type="revolute">
    <parent link="u4_cross"/>
    <child link="cylinder4"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-0.06904629633614091 0.8804637610931756 0.4690588175953218"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="cylinder4">
    <inertial>
      <origin xyz="0.002335633104564658 -0.029783499143346895 0.05625" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0008764628211435645" ixy="1.27783057577497e-05" ixz="-2.413348731839601e-05" iyy="0.0007145186494347857" iyz="0.00030774512378192856" izz="0.00029624833071000326"/>
    </inertial>
    <visual>
      <origin xyz="0.002335633104564658 -0.029783499143346895 0.05625" rpy="0 0.4882247857805304 -1.4925361188325272"/>
      <geometry><cylinder radius="0.020999999999999998" length="0.12738248707292354"/></geometry>
    </visual>
  </link>
  <joint name="leg4" type="prismatic">
    <parent link="cylinder4"/>
    <child link="rod4"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0.03667118076015523 -0.46762313764994284 0.8831669296549088"/>
    <limit lower="-0.08" upper="0.08" effort="1000" velocity="10"/>
  </joint>
  <link name="rod4">
    <inertial>
      <origin xyz="0.007525928892486119 -0.09596905279522887 0.18124999999999997" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0006220649003307706" ixy="1.010218122253693e-05" ixz="-1.907927913482385e-05" iyy="0.0004940362397594317" iyz="0.00024329493046538185" izz="0.0001633630942054198"/>
    </inertial>
    <visual>
      <origin xyz="0.007525928892486119 -0.09596905279522888 0.18125" rpy="0 0.48822478578053063 -1.4925361188325272"/>
      <geometry><cylinder radius="0.015" length="0.15568970642246213"/></geometry>
    </visual>
  </link>
  <joint name="tip4_fixed" type="fixed">
    <parent link="rod4"/>
    <child link="tip4"/>
    <origin xyz="0.010380591575842923 -0.13237110730376397 0.25" rpy="0 0 0"/>
  </joint>
  <link name="tip4">
  </link>
  <joint name="u5_a" type="revolute">
    <parent link="base"/>
    <child link="u5_cross"/>
    <origin xyz="-0.1285575219373079 -0.15320888862379559 0" rpy="0 0 0"/>
    <axis xyz="-0.9969392325833696 0.07818034622641552 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="u5_cross">
  </link>
  <joint name="u5_b" type="revolute">
    <parent link="u5_cross"/>
    <child link="cylinder5"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-0.06904629633614114 -0.8804637610931756 0.4690588175953216"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="cylinder5">
    <inertial>
      <origin xyz="0.0023356331045646644 0.02978349914334688 0.05625" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0008764628211435645" ixy="-1.2778305757749731e-05" ixz="-2.413348731839608e-05" iyy="0.0007145186494347858" iyz="-0.00030774512378192845" izz="0.0002962483307100031"/>
    </inertial>
    <visual>
      <origin xyz="0.0023356331045646644 0.02978349914334688 0.05625" rpy="0 0.4882247857805304 1.492536118832527"/>
      <geometry><cylinder radius="0.020999999999999998" length="0.12738248707292354"/></geometry>
    </visual>
  </link>
  <joint name="leg5" type="prismatic">
    <parent link="cylinder5"/>
    <child link="rod5"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0.03667118076015533 0.4676231376499427 0.883166929654909"/>
    <limit lower="-0.08" upper="0.08" effort="1000" velocity="10"/>
  </joint>
  <link name="rod5">
    <inertial>
      <origin xyz="0.007525928892486139 0.09596905279522883 0.18124999999999997" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0006220649003307706" ixy="-1.0102181222536956e-05" ixz="-1.9079279134823906e-05" iyy="0.0004940362397594317" iyz="-0.0002432949304653818" izz="0.00016336309420541967"/>
    </inertial>
    <visual>
      <origin xyz="0.007525928892486139 0.09596905279522883 0.18125" rpy="0 0.4882247857805302 1.492536118832527"/>
      <geometry><cylinder radius="0.015" length="0.1556897064224621"/></geometry>
    </visual>
  </link>
  <joint name="tip5_fixed" type="fixed">
    <parent link="rod5"/>
    <child link="tip5"/>
    <origin xyz="0.010380591575842951 0.13237110730376392 0.25" rpy="0 0 0"/>
  </joint>
  <link name="tip5">
  </link>
  <joint name="u6_a" type="revolute">
    <parent link="base"/>
    <child link="u6_cross"/>
    <origin xyz="-0.06840402866513372 -0.1879385241571817 0" rpy="0 0 0"/>
    <axis xyz="-0.5661757822004234 0.8242845283333533 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="u6_cross">
  </link>
  <joint name="u6_b" type="revolute">
    <parent link="u6_cross"/>
    <child link="cylinder6"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-0.7279808360502124 -0.5000277272109144 0.4690588175953218"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="10"/>
  </joint>
  <link name="cylinder6">
    <inertial>
      <origin xyz="0.02462545031944815 0.016914467174146363 0.05625" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0007660710297655167" ixy="-7.651303622619074e-05" ixz="-0.0002544483514267387" iyy="0.0008249104408128336" iyz="-0.00017477277499060483" izz="0.00029624833071000326"/>
    </inertial>
    <visual>
      <origin xyz="0.02462545031944815 0.016914467174146363 0.05625" rpy="0 0.4882247857805304 0.6018589835606684"/>
      <geometry><cylinder radius="0.020999999999999998" length="0.12738248707292354"/></geometry>
    </visual>
  </link>
  <joint name="leg6" type="prismatic">
    <parent link="cylinder6"/>
    <child link="rod6"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0.38663792622216026 0.26556974295003705 0.8831669296549088"/>
    <limit lower="-0.08" upper="0.08" effort="1000" velocity="10"/>
  </joint>
  <link name="rod6">
    <inertial>
      <origin xyz="0.07934867325155513 0.05450217200558271 0.18124999999999997" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0005347921504746175" ixy="-6.0489126844905825e-05" ixz="-0.0002011599508275773" iyy="0.0005813089896155848" iyz="-0.00013817060564934278" izz="0.0001633630942054198"/>
    </inertial>
    <visual>
      <origin xyz="0.07934867325155515 0.054502172005582716 0.18125" rpy="0 0.48822478578053063 0.6018589835606682"/>
      <geometry><cylinder radius="0.015" length="0.15568970642246213"/></geometry>
    </visual>
  </link>
  <joint name="tip6_fixed" type="fixed">
    <parent link="rod6"/>
    <child link="tip6"/>
    <origin xyz="0.109446445864214 0.07517540966287271 0.25" rpy="0 0 0"/>
  </joint>
  <link name="tip6">
  </link>
  <joint name="anchor2_fixed" type="fixed">
    <parent link="platform"/>
    <child link="anchor2"/>
    <origin xyz="0.07713451316238472 0.09192533317427735 0" rpy="0 0 0"/>
  </joint>
  <link name="anchor2">
  </link>
  <joint name="anchor3_fixed" type="fixed">
    <parent link="platform"/>
    <child link="anchor3"/>
    <origin xyz="0.04104241719908026 0.112763114494309 0" rpy="0 0 0"/>
  </joint>
  <link name="anchor3">
  </link>
  <joint name="anchor4_fixed" type="fixed">
    <parent link="platform"/>
    <child link="anchor4"/>
    <origin xyz="-0.11817693036146495 0.020837781320031633 0" rpy="0 0 0"/>
  </joint>
  <link name="anchor4">
  </link>
  <joint name="anchor5_fixed" type="fixed">
    <parent link="platform"/>
    <child link="anchor5"/>
    <origin xyz="-0.11817693036146495 -0.020837781320031657 0" rpy="0 0 0"/>
  </joint>
  <link name="anchor5">
  </link>
  <joint name="anchor6_fixed" type="fixed">
    <parent link="platform"/>
    <child link="anchor6"/>
    <origin xyz="0.04104241719908028 -0.112763114494309 0" rpy="0 0 0"/>
  </joint>
  <link name="anchor6">
  </link>
</robot>
