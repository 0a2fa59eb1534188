<?xml version="1.0"?>
<!--
  Universal Robots UR5, written for safegrip from the manufacturer's published parameters.

  Source of every number: ros-industrial/universal_robot, noetic-devel, ur_description
    config/ur5/default_kinematics.yaml   joint origins below (DH d1 0.089159, a2 -0.425, a3 -0.39225,
                                         d4 0.10915, d5 0.09465, d6 0.0823)
    config/ur5/physical_parameters.yaml  link masses, cylinder radii/lengths, inertial origins
    urdf/inc/ur_macro.xacro              frame layout (base_link_inertia rotated pi about z, flange, tool0)
  Inertias are solid cylinders, ixx = iyy = m(3r^2+L^2)/12, izz = m r^2/2, no products (as upstream).
  Rotor inertia of the UR5's own drives is not published and is not modelled.
  Geometry is primitive (cylinders) and visual only: safegrip simulates contact at the hand.
  Parameter set: pre2019. Identical to ur5.urdf except the three wrist inertias, which use the
  radius="0.6" (metres) bug of the UR5 URDFs dated before mid-2019 (hydro/indigo, example-robot-data):
  r = 0.6 m with L = 0.12, 0.12, 0.0345 m (inertial origins as in ur5.urdf). The Exploratory
  Hand paper's Fig. 4 was most likely computed with this file. tests/models checks the two files
  differ in nothing else.
-->
<robot name="ur5">
  <link name="base_link"/>
  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/>
    <child link="base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>
  <link name="base_link_inertia">
    <inertial>
      <!-- solid cylinder m=4.0 kg, r=0.06 m, L=0.05 m: ixx = iyy = m(3r^2+L^2)/12, izz = m r^2/2 -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.004433333333" ixy="0" ixz="0" iyy="0.004433333333" iyz="0" izz="0.0072"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0445"/>
      <geometry><cylinder radius="0.06" length="0.089"/></geometry>
      <material name="ur_grey"><color rgba="0.7 0.7 0.7 1"/></material>
    </visual>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.089159" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <!-- solid cylinder m=3.7 kg, r=0.075 m, L=0.178 m: ixx = iyy = m(3r^2+L^2)/12, izz = m r^2/2 -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="0.01497235833" ixy="0" ixz="0" iyy="0.01497235833" iyz="0" izz="0.01040625"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="ur_blue"><color rgba="0.3 0.5 0.8 1"/></material>
    </visual>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/>
  </joint>
  <link name="upper_arm_link">
    <inertial>
      <!-- solid cylinder m=8.393 kg, r=0.06 m, L=0.425 m: ixx = iyy = m(3r^2+L^2)/12, izz = m r^2/2 -->
      <origin xyz="-0.2125 0 0.136" rpy="0 1.5707963267948966 0"/>
      <mass value="8.393"/>
      <inertia ixx="0.1338858354" ixy="0" ixz="0" iyy="0.1338858354" iyz="0" izz="0.0151074"/>
    </inertial>
    <visual>
      <origin xyz="-0.2125 0 0.136" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.054" length="0.425"/></geometry>
      <material name="ur_grey"/>
    </visual>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150" velocity="3.141592653589793"/>
  </joint>
  <link name="forearm_link">
    <inertial>
      <!-- solid cylinder m=2.275 kg, r=0.06 m, L=0.39225 m: ixx = iyy = m(3r^2+L^2)/12, izz = m r^2/2 -->
      <origin xyz="-0.196125 0 0.0165" rpy="0 1.5707963267948966 0"/>
      <mass value="2.275"/>
      <inertia ixx="0.03121680352" ixy="0" ixz="0" iyy="0.03121680352" iyz="0" izz="0.004095"/>
    </inertial>
    <visual>
      <origin xyz="-0.196125 0 0.0165" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.39225"/></geometry>
      <material name="ur_grey"/>
    </visual>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.39225 0 0.10915" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <link name="wrist_1_link">
    <inertial>
      <!-- solid cylinder m=1.219 kg, r=0.6 m, L=0.12 m: ixx = iyy = m(3r^2+L^2)/12, izz = m r^2/2 -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.1111728" ixy="0" ixz="0" iyy="0.1111728" iyz="0" izz="0.21942"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.09"/></geometry>
      <material name="ur_blue"/>
    </visual>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 -0.09465 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <link name="wrist_2_link">
    <inertial>
      <!-- solid cylinder m=1.219 kg, r=0.6 m, L=0.12 m: ixx = iyy = m(3r^2+L^2)/12, izz = m r^2/2 -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.1111728" ixy="0" ixz="0" iyy="0.1111728" iyz="0" izz="0.21942"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.04" length="0.09"/></geometry>
      <material name="ur_blue"/>
    </visual>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0.0823 0" rpy="1.5707963267948966 3.141592653589793 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/>
  </joint>
  <link name="wrist_3_link">
    <inertial>
      <!-- solid cylinder m=0.1879 kg, r=0.6 m, L=0.0345 m: ixx = iyy = m(3r^2+L^2)/12, izz = m r^2/2 -->
      <origin xyz="0 0 -0.01525" rpy="0 0 0"/>
      <mass value="0.1879"/>
      <inertia ixx="0.01692963733" ixy="0" ixz="0" iyy="0.01692963733" iyz="0" izz="0.033822"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.01525"/>
      <geometry><cylinder radius="0.0375" length="0.0305"/></geometry>
      <material name="ur_grey"/>
    </visual>
  </link>
  <!-- flange: x along the tool axis (ROS-Industrial convention); tool0: z along the tool axis -->
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>
  <link name="flange"/>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>
  <link name="tool0"/>
  <transmission name="shoulder_pan_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder_pan_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="shoulder_pan_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="shoulder_lift_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder_lift_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="shoulder_lift_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="elbow_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="elbow_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="elbow_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="wrist_1_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wrist_1_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="wrist_1_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="wrist_2_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wrist_2_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="wrist_2_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="wrist_3_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wrist_3_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="wrist_3_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
</robot>
