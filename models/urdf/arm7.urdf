<?xml version="1.0"?>
<!--
  arm7.urdf: a 7-DoF anthropomorphic right arm of human size, in the spirit of
  DLR's neoDavid (thesis 2.1.1), mounted on a fixed torso.

  The dimensions, masses and inertias are APPROXIMATIONS of a human-size arm:
  no public neoDavid model exists.  Upper arm 0.30 m, forearm 0.28 m, hand
  with a tool-centre-point (frame "tcp") 0.12 m beyond the wrist; total arm
  mass about 4.9 kg.  Inertias are those of the solid cylinders/boxes drawn.

  World frame: x forward, y left, z up.  The torso link is welded to the
  world; the right shoulder (joints 1-3, intersecting axes) sits at
  (0, -0.22, 1.40) m.  In the zero configuration the arm hangs straight down.

    joint1  shoulder flexion     axis -y   (positive lifts the arm forward)
    joint2  shoulder abduction   axis -x   (positive moves the arm outward, to -y)
    joint3  humeral rotation     axis  z   (along the upper arm)
    joint4  elbow flexion        axis -y   (positive bends the forearm forward)
    joint5  forearm rotation     axis  z   (along the forearm)
    joint6  wrist flexion        axis -y
    joint7  wrist deviation      axis  x

  Joints 1-4 carry FSJ-like springs, 5-7 softer ones; the springs and the
  motors are NOT in this file (they live in the ElasticJoints system): every
  joint has a transmission with zero rotor inertia, so the plant's actuation
  input receives the spring torques directly (add_arm_plant lifts the
  actuators' effort limits; the effort values below are the motors' nominal
  torque limits).  Joints have no damping or
  friction here.  The 5-DoF arm of the thesis's experiments (joints 6 and 7
  locked) is made by seds_drake.diagrams.arm.add_arm_plant(n_dof=5), which
  turns joint6/joint7 into fixed joints and drops their transmissions.
-->
<robot name="arm7">
  <material name="torso_grey"><color rgba="0.55 0.55 0.6 1"/></material>
  <material name="link_blue"><color rgba="0.25 0.45 0.8 1"/></material>
  <material name="joint_dark"><color rgba="0.2 0.2 0.25 1"/></material>
  <material name="hand_orange"><color rgba="0.9 0.55 0.2 1"/></material>

  <link name="world"/>

  <link name="torso">
    <inertial>
      <origin xyz="0 0 1.10"/>
      <mass value="20.0"/>
      <inertia ixx="0.86" ixy="0" ixz="0" iyy="0.75" iyz="0" izz="0.42"/>
    </inertial>
    <visual>
      <origin xyz="0 0 1.10"/>
      <geometry><box size="0.25 0.36 0.60"/></geometry>
      <material name="torso_grey"/>
    </visual>
  </link>
  <joint name="torso_weld" type="fixed">
    <parent link="world"/>
    <child link="torso"/>
    <origin xyz="0 0 0"/>
  </joint>

  <!-- Shoulder: three intersecting axes at the shoulder centre. -->
  <link name="shoulder_link1">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0010" ixy="0" ixz="0" iyy="0.0010" iyz="0" izz="0.0010"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="torso"/>
    <child link="shoulder_link1"/>
    <origin xyz="0 -0.22 1.40"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.0" upper="3.1" effort="300" velocity="4"/>
  </joint>

  <link name="shoulder_link2">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0010" ixy="0" ixz="0" iyy="0.0010" iyz="0" izz="0.0010"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="shoulder_link1"/>
    <child link="shoulder_link2"/>
    <origin xyz="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.3" upper="2.6" effort="300" velocity="4"/>
  </joint>

  <!-- Upper arm: solid cylinder r = 0.045 m, 0.30 m, 2.0 kg. -->
  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 -0.15"/>
      <mass value="2.0"/>
      <inertia ixx="0.0160" ixy="0" ixz="0" iyy="0.0160" iyz="0" izz="0.0020"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15"/>
      <geometry><cylinder radius="0.045" length="0.30"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="shoulder_link2"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" effort="300" velocity="4"/>
  </joint>

  <!-- Elbow housing and proximal forearm: cylinder r = 0.04 m, 0.10 m, 0.5 kg. -->
  <link name="forearm_proximal">
    <inertial>
      <origin xyz="0 0 -0.05"/>
      <mass value="0.5"/>
      <inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0004"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.05"/>
      <geometry><cylinder radius="0.04" length="0.10"/></geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.045" length="0.10"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm_proximal"/>
    <origin xyz="0 0 -0.30"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="2.5" effort="300" velocity="4"/>
  </joint>

  <!-- Distal forearm (rotates about its axis): cylinder r = 0.035 m, 0.18 m, 0.8 kg. -->
  <link name="forearm_distal">
    <inertial>
      <origin xyz="0 0 -0.09"/>
      <mass value="0.8"/>
      <inertia ixx="0.0024" ixy="0" ixz="0" iyy="0.0024" iyz="0" izz="0.0005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.09"/>
      <geometry><cylinder radius="0.035" length="0.18"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="forearm_proximal"/>
    <child link="forearm_distal"/>
    <origin xyz="0 0 -0.10"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" effort="100" velocity="5"/>
  </joint>

  <!-- Wrist: two intersecting axes. -->
  <link name="wrist_link">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00005" ixy="0" ixz="0" iyy="0.00005" iyz="0" izz="0.00005"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="forearm_distal"/>
    <child link="wrist_link"/>
    <origin xyz="0 0 -0.18"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.2" upper="1.2" effort="100" velocity="5"/>
  </joint>

  <!-- Hand: box 0.03 x 0.08 x 0.10 m, 0.4 kg, centre 0.06 m beyond the wrist. -->
  <link name="hand">
    <inertial>
      <origin xyz="0 0 -0.06"/>
      <mass value="0.4"/>
      <inertia ixx="0.00055" ixy="0" ixz="0" iyy="0.00036" iyz="0" izz="0.00024"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.06"/>
      <geometry><box size="0.03 0.08 0.10"/></geometry>
      <material name="hand_orange"/>
    </visual>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="wrist_link"/>
    <child link="hand"/>
    <origin xyz="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="100" velocity="5"/>
  </joint>

  <!-- Tool-centre point: between the fingertips, 0.12 m beyond the wrist centre. -->
  <link name="tcp"/>
  <joint name="tcp_weld" type="fixed">
    <parent link="hand"/>
    <child link="tcp"/>
    <origin xyz="0 0 -0.12"/>
  </joint>

  <!-- One actuator per joint with zero rotor inertia: motors live in ElasticJoints. -->
  <transmission name="joint1_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="joint1_actuator"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="joint2_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="joint2_actuator"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="joint3_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint3"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="joint3_actuator"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="joint4_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint4"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="joint4_actuator"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="joint5_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint5"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="joint5_actuator"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="joint6_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint6"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="joint6_actuator"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="joint7_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint7"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="joint7_actuator"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
</robot>
