<!--
  FANUC LR Mate 200iD/7L with a 6-axis F/T sensor and a square peg.

  Kinematics: ROS-Industrial fanuc_lrmate200id_support, lrmate200id7l macro (each
  joint origin relative to its parent, joint axes as published). Units: m, kg, rad.

  Masses and inertias are PLAUSIBLE APPROXIMATIONS, not FANUC data: the mechanical
  unit is ~25 kg in all (base 4.5 kg, moving links 20.5 kg), each link approximated as a
  solid cylinder/box about its centre of mass. Armature stands in for the reflected
  rotor inertia of the geared servo motors.

  The tool frame (site "tool", peg tip, z along the peg) is the default; the loader
  moves it to the configured tool offset in both MuJoCo and pinocchio.
  This file holds the robot only; scenes (floor, hole) are composed around it in code.
-->
<mujoco model="lrmate200id7l">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <joint damping="2.0" frictionloss="0.0"/>
    <geom contype="0" conaffinity="0" rgba="0.95 0.85 0.10 1"/>
    <default class="peg">
      <geom contype="1" conaffinity="1" condim="3" friction="0.8 0.005 0.0001" rgba="0.6 0.6 0.65 1"/>
    </default>
  </default>

  <worldbody>
    <body name="base_link" pos="0 0 0">
      <inertial pos="0 0 0.08" mass="4.5" diaginertia="0.03 0.03 0.03"/>
      <geom type="cylinder" size="0.09 0.08" pos="0 0 0.08" rgba="0.2 0.2 0.2 1"/>
      <body name="link_1" gravcomp="1" pos="0 0 0.330">
        <joint name="joint_1" type="hinge" axis="0 0 1" range="-2.9671 2.9671" armature="1.2"/>
        <inertial pos="0.02 0 -0.08" mass="6.0" diaginertia="0.060 0.060 0.045"/>
        <geom type="cylinder" size="0.075 0.08" pos="0 0 -0.08"/>
        <body name="link_2" gravcomp="1" pos="0.050 0 0">
          <joint name="joint_2" type="hinge" axis="0 1 0" range="-1.7453 2.5307" armature="1.2"/>
          <inertial pos="0 -0.02 0.22" mass="5.5" diaginertia="0.105 0.105 0.012"/>
          <geom type="capsule" size="0.05" fromto="0 0 0 0 0 0.44"/>
          <body name="link_3" gravcomp="1" pos="0 0 0.440">
            <joint name="joint_3" type="hinge" axis="0 -1 0" range="-1.2217 3.7176" armature="0.8"/>
            <inertial pos="0.02 0 0.02" mass="4.5" diaginertia="0.020 0.020 0.015"/>
            <geom type="cylinder" size="0.06 0.06" euler="1.5707963267948966 0 0"/>
            <body name="link_4" gravcomp="1" pos="0 0 0.035">
              <joint name="joint_4" type="hinge" axis="-1 0 0" range="-3.3161 3.3161" armature="0.2"/>
              <inertial pos="0.21 0 0" mass="3.0" diaginertia="0.004 0.046 0.046"/>
              <geom type="capsule" size="0.04" fromto="0.06 0 0 0.39 0 0"/>
              <body name="link_5" gravcomp="1" pos="0.420 0 0">
                <joint name="joint_5" type="hinge" axis="0 -1 0" range="-2.1817 2.1817" armature="0.15"/>
                <inertial pos="0.03 0 0" mass="1.2" diaginertia="0.0015 0.0015 0.0012"/>
                <geom type="cylinder" size="0.035 0.035" euler="1.5707963267948966 0 0"/>
                <body name="link_6" gravcomp="1" pos="0.080 0 0">
                  <joint name="joint_6" type="hinge" axis="-1 0 0" range="-6.2832 6.2832" armature="0.1"/>
                  <inertial pos="-0.005 0 0" mass="0.3" diaginertia="0.0003 0.0002 0.0002"/>
                  <geom type="cylinder" size="0.03 0.005" pos="-0.005 0 0" euler="0 1.5707963267948966 0" rgba="0.2 0.2 0.2 1"/>
                  <!-- flange frame: z out of the flange (along link_6 x) -->
                  <site name="flange" pos="0 0 0" euler="0 1.5707963267948966 0"/>
                  <!-- tool frame (peg tip, z along the peg); kept in link_6 so that every parser agrees
                       on it; the loader re-places it from the configured flange->tool offset -->
                  <site name="tool" pos="0.099 0 0" euler="0 1.5707963267948966 0"/>
                  <!-- F/T sensor, 25 mm thick: housing on the robot side, measuring plate on the tool side. -->
                  <body name="ft_sensor" gravcomp="1" pos="0 0 0" euler="0 1.5707963267948966 0">
                    <inertial pos="0 0 0.0125" mass="0.25" diaginertia="0.00015 0.00015 0.00025"/>
                    <geom type="cylinder" size="0.04 0.0125" pos="0 0 0.0125" rgba="0.3 0.3 0.35 1"/>
                    <body name="tool_mount" pos="0 0 0.025">
                      <site name="ft" pos="0 0 0"/>
                      <!-- peg holder + square peg (19 x 19 x 44 mm); holder and peg carry 0.5 kg together -->
                      <inertial pos="0 0 0.030" mass="0.5" diaginertia="0.0002 0.0002 0.00006"/>
                      <geom type="cylinder" size="0.02 0.015" pos="0 0 0.015" rgba="0.3 0.3 0.3 1"/>
                      <geom name="peg" class="peg" type="box" size="0.0095 0.0095 0.022" pos="0 0 0.052"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Industrial servo: a position loop on the integral of the commanded velocity
         (intvelocity, q_ref = integral of qdot_cmd) plus velocity feedback (velocity).
         Both take the same control, the commanded joint velocity in rad/s. -->
    <intvelocity name="servo_pos_1" joint="joint_1" kp="30000" actrange="-2.9671 2.9671"/>
    <intvelocity name="servo_pos_2" joint="joint_2" kp="30000" actrange="-1.7453 2.5307"/>
    <intvelocity name="servo_pos_3" joint="joint_3" kp="20000" actrange="-1.2217 3.7176"/>
    <intvelocity name="servo_pos_4" joint="joint_4" kp="4000" actrange="-3.3161 3.3161"/>
    <intvelocity name="servo_pos_5" joint="joint_5" kp="3000" actrange="-2.1817 2.1817"/>
    <intvelocity name="servo_pos_6" joint="joint_6" kp="2000" actrange="-6.2832 6.2832"/>
    <velocity name="servo_vel_1" joint="joint_1" kv="800"/>
    <velocity name="servo_vel_2" joint="joint_2" kv="800"/>
    <velocity name="servo_vel_3" joint="joint_3" kv="500"/>
    <velocity name="servo_vel_4" joint="joint_4" kv="100"/>
    <velocity name="servo_vel_5" joint="joint_5" kv="80"/>
    <velocity name="servo_vel_6" joint="joint_6" kv="50"/>
  </actuator>

  <sensor>
    <force name="ft_force" site="ft"/>
    <torque name="ft_torque" site="ft"/>
  </sensor>
</mujoco>
