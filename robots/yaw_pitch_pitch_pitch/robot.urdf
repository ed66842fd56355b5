<?xml version="1.0"?>
<!--
  4-DoF yaw-pitch-pitch-pitch arm: the CAD (nominal) model. Kinematics and inertia are identical to
  robot.xml; every number and its origin is listed in README.md next to this file.
  q = 0: the arm points straight up. joint1 yaws about the vertical z axis, joint2, joint3 and
  joint4 (a wrist) pitch about parallel horizontal y axes.
-->
<robot name="yaw_pitch_pitch_pitch">
  <!-- MuJoCo compiles URDF directly. Keep every link as its own body (no fusing), take mass and
       inertia from the <inertial> elements only (never from geometry), and leave the inertia
       tensors exactly as written (no balancing). -->
  <mujoco>
    <compiler fusestatic="false" discardvisual="false" inertiafromgeom="false"
              balanceinertia="false" strippath="false"/>
  </mujoco>

  <material name="grey"><color rgba="0.7 0.7 0.75 1"/></material>
  <material name="dark"><color rgba="0.3 0.3 0.3 1"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.011" iyy="0.011" izz="0.016" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.10"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0064" iyy="0.0064" izz="0.0045" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.14"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.22" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.060" iyy="0.060" izz="0.008" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.20" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.40"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <link name="link3">
    <inertial>
      <origin xyz="0 0.01 0.17" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.032" iyy="0.032" izz="0.006" ixy="0" ixz="0" iyz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.35"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.004" iyy="0.004" izz="0.001" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.12"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="150" velocity="5.0"/>
  </joint>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="150" velocity="5.0"/>
  </joint>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.40" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="150" velocity="5.0"/>
  </joint>

  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.35" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="40" velocity="5.0"/>
  </joint>
</robot>
