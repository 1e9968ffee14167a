<?xml version="1.0"?>
<!--
  The 3-DOF recovery arm of Jiang et al. 2019, section 4.1.

  Frames (see recovery_drake/frames.py): the model's root frame is the arm
  base frame A.  Joint 1 (yaw) turns about +z_A; link 1 extends l1 = 0.5 m
  along +z_A.  The shoulder frame is link 1's end rotated Rx(90 deg) (eq 2),
  so joints 2 and 3 (pitch) turn about that frame's z axis, which is -y of
  link 1; links 2 and 3 extend along their own +x.  q2 > 0 raises link 2
  towards +z_A.  The tip point T is 0.5 m along +x of link 3.

  Mass properties, all with density rho = 2700 kg/m^3 (aluminium):
    link 1, solid cylinder r = 0.03 m, L = 0.5 m, axis along z:
      m1  = rho pi r^2 L        = 2700 * pi * 0.0009 * 0.5   = 3.817035 kg
      Izz = m1 r^2 / 2          = 3.817035 * 0.0009 / 2      = 0.001717666 kg m^2
      Ixx = Iyy = m1 (3 r^2 + L^2) / 12
                                = 3.817035 * 0.2527 / 12     = 0.080380397 kg m^2
    links 2 and 3, cuboid a = b = 0.05 m across, L = 0.5 m along x:
      m   = rho a b L           = 2700 * 0.05 * 0.05 * 0.5   = 3.375 kg
      Ixx = m (a^2 + b^2) / 12  = 3.375 * 0.005 / 12         = 0.00140625 kg m^2
      Iyy = Izz = m (a^2 + L^2) / 12
                                = 3.375 * 0.2525 / 12        = 0.071015625 kg m^2
  The centre of mass of every link is at its geometric centre (l_i / 2 from
  its joint).  tests/test_arm_model.py recomputes these numbers from the
  geometry and checks them against the parsed plant.

  Limits: all joints are limited to [-pi, pi] (joint 1 is the IK planner's
  atan2 range).  Drake's continuous-time MultibodyPlant does not enforce
  position limits, so these are documentary.  Effort limits are 150 N m for
  every joint; the plant DOES enforce them: it saturates the actuation input
  at +-150 N m (tests/test_arm_model.py shows it).  trajectory.csv logs the
  plant's net actuation, i.e. the torque after saturation.
-->
<robot name="recovery_arm">
  <link name="base">
    <visual>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.02"/></geometry>
      <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
    </visual>
  </link>

  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="3.817035074111598"/>
      <inertia ixx="0.080380397" ixy="0" ixz="0" iyy="0.080380397" iyz="0" izz="0.001717665783"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.5"/></geometry>
      <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.5"/></geometry>
    </collision>
  </link>

  <link name="link2">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="3.375"/>
      <inertia ixx="0.00140625" ixy="0" ixz="0" iyy="0.071015625" iyz="0" izz="0.071015625"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <geometry><box size="0.5 0.05 0.05"/></geometry>
      <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
    <collision>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <geometry><box size="0.5 0.05 0.05"/></geometry>
    </collision>
  </link>

  <link name="link3">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="3.375"/>
      <inertia ixx="0.00140625" ixy="0" ixz="0" iyy="0.071015625" iyz="0" izz="0.071015625"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <geometry><box size="0.5 0.05 0.05"/></geometry>
      <material name="green"><color rgba="0.2 0.7 0.3 1"/></material>
    </visual>
    <collision>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <geometry><box size="0.5 0.05 0.05"/></geometry>
    </collision>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150" velocity="10"/>
  </joint>

  <!-- eq (2): the shoulder frame is Rx(90 deg) of link 1's end. -->
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.5" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150" velocity="10"/>
  </joint>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150" velocity="10"/>
  </joint>

  <transmission type="SimpleTransmission" name="joint1_transmission">
    <joint name="joint1"/>
    <actuator name="joint1_motor"/>
  </transmission>
  <transmission type="SimpleTransmission" name="joint2_transmission">
    <joint name="joint2"/>
    <actuator name="joint2_motor"/>
  </transmission>
  <transmission type="SimpleTransmission" name="joint3_transmission">
    <joint name="joint3"/>
    <actuator name="joint3_motor"/>
  </transmission>
</robot>
