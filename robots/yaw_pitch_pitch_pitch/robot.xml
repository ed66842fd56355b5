<!--
  4-DoF yaw-pitch-pitch-pitch arm (plant model). Kinematics and inertia are identical to robot.urdf;
  every number and its origin is listed in README.md next to this file.
  q = 0: the arm points straight up. joint1 yaws about the vertical z axis, joint2, joint3 and
  joint4 (a wrist) pitch about parallel horizontal y axes. The first three joints are the paper arm
  of ../yaw_pitch_pitch; this robot exists to run the pipeline on more than three joints.
-->
<mujoco model="yaw_pitch_pitch_pitch">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false" balanceinertia="false"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <!-- Visual only: no contacts, and geoms never contribute mass (inertiafromgeom=false). -->
    <geom contype="0" conaffinity="0" group="1" rgba="0.7 0.7 0.75 1"/>
    <!-- The CAD model has no joint friction, damping or rotor inertia; the plant config adds them. -->
    <joint type="hinge" damping="0" armature="0" frictionloss="0"/>
    <motor ctrllimited="false" gear="1"/>
  </default>

  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <body name="base_link">
      <geom type="cylinder" size="0.08 0.05" pos="0 0 0.05" rgba="0.3 0.3 0.3 1"/>

      <body name="link1" pos="0 0 0.10">
        <joint name="joint1" axis="0 0 1" range="-1.5 1.5"/>
        <inertial pos="0 0 0.06" mass="2.5" fullinertia="0.0064 0.0064 0.0045 0 0 0"/>
        <geom type="cylinder" size="0.06 0.07" pos="0 0 0.07"/>

        <body name="link2" pos="0 0 0.12">
          <joint name="joint2" axis="0 1 0" range="-1.5 1.5"/>
          <inertial pos="0 0 0.22" mass="4.0" fullinertia="0.060 0.060 0.008 0 0 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.40" size="0.05"/>

          <body name="link3" pos="0 0 0.40">
            <joint name="joint3" axis="0 1 0" range="-1.5 1.5"/>
            <inertial pos="0 0.01 0.17" mass="3.0" fullinertia="0.032 0.032 0.006 0 0 0.001"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.35" size="0.04"/>

            <body name="link4" pos="0 0 0.35">
              <joint name="joint4" axis="0 1 0" range="-1.5 1.5"/>
              <inertial pos="0 0 0.08" mass="2.0" fullinertia="0.004 0.004 0.001 0 0 0"/>
              <geom type="capsule" fromto="0 0 0 0 0 0.12" size="0.03"/>
              <site name="ee" pos="0 0 0.12" size="0.02"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="motor1" joint="joint1"/>
    <motor name="motor2" joint="joint2"/>
    <motor name="motor3" joint="joint3"/>
    <motor name="motor4" joint="joint4"/>
  </actuator>
</mujoco>
