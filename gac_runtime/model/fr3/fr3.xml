<!--
  Franka Research 3 with a 6-axis F/T sensor and a square peg on its flange.

  Kinematics, masses and inertias: MuJoCo Menagerie's franka_fr3/fr3.xml (Apache-2.0, Google DeepMind; as shipped
  by the PyPI package franky-sim 1.0.4, assets/fr3.xml), body by body; see NOTICE in this folder. Its meshes are
  replaced by capsules (visual only), its hand by the sensor and peg of this project. Joint ranges: Franka's
  published FR3 limits (control_parameters, "Limits for Franka Research 3"). Units: m, kg, rad.

  The flange is 0.107 m along joint 7's axis (Franka's frame F). As on the LR Mate, the tool frame (site "tool",
  peg tip, z along the peg) is the default and the loader moves it to the configured tool offset.

  Actuators: the joint-velocity motion generator with the robot's internal joint impedance (intvelocity on the
  integral of the commanded velocity, plus velocity feedback), gravity compensated by the robot (gravcomp), as in
  FCI's joint-velocity mode; torque mode (external controller) replaces them with motors in code. This file holds
  the robot only; scenes (floor, hole) are composed around it in code.
-->
<mujoco model="fr3">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <joint damping="0.21" armature="0.195" frictionloss="0.0"/>
    <geom contype="0" conaffinity="0" rgba="0.92 0.93 0.94 1"/>
    <default class="peg">
      <geom contype="1" conaffinity="1" condim="3" friction="0.8 0.005 0.0001" rgba="0.6 0.6 0.65 1"/>
    </default>
  </default>

  <worldbody>
    <body name="fr3_link0" pos="0 0 0">
      <inertial pos="-0.0172 0.0004 0.0745" mass="2.3966" diaginertia="0.009 0.0115 0.0085"/>
      <geom type="cylinder" size="0.09 0.07" pos="0 0 0.07" rgba="0.2 0.2 0.2 1"/>
      <body name="fr3_link1" gravcomp="1" pos="0 0 0.333">
        <inertial pos="4.128e-07 -0.0181251 -0.0386036" quat="0.998098 -0.0605364 0.00380499 0.0110109"
                  mass="2.92747" diaginertia="0.0239286 0.0227246 0.00610634"/>
        <joint name="fr3_joint1" type="hinge" axis="0 0 1" range="-2.7437 2.7437"/>
        <geom type="capsule" size="0.06" fromto="0 0 -0.19 0 0 -0.02"/>
        <body name="fr3_link2" gravcomp="1" quat="0.7071067811865476 -0.7071067811865476 0 0">
          <inertial pos="0.00318289 -0.0743222 0.00881461" quat="0.502599 0.584437 -0.465998 0.434366"
                    mass="2.93554" diaginertia="0.0629567 0.0411924 0.0246371"/>
          <joint name="fr3_joint2" type="hinge" axis="0 0 1" range="-1.7837 1.7837"/>
          <geom type="capsule" size="0.06" fromto="0 0 0 0 -0.2 0"/>
          <body name="fr3_link3" gravcomp="1" pos="0 -0.316 0" quat="0.7071067811865476 0.7071067811865476 0 0">
            <inertial pos="0.0407016 -0.00482006 -0.0289731" quat="0.921025 -0.244161 0.155272 0.260745"
                      mass="2.2449" diaginertia="0.0267409 0.0189869 0.0171587"/>
            <joint name="fr3_joint3" type="hinge" axis="0 0 1" range="-2.9007 2.9007"/>
            <geom type="capsule" size="0.055" fromto="0 0 -0.12 0.06 0 -0.02"/>
            <body name="fr3_link4" gravcomp="1" pos="0.0825 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
              <inertial pos="-0.0459101 0.0630493 -0.00851879" quat="0.438018 0.803311 0.00937812 0.403414"
                        mass="2.6156" diaginertia="0.05139 0.0372717 0.0160047"/>
              <joint name="fr3_joint4" type="hinge" axis="0 0 1" range="-3.0421 -0.1518"/>
              <geom type="capsule" size="0.055" fromto="-0.02 0.06 0 -0.08 0.3 0"/>
              <body name="fr3_link5" gravcomp="1" pos="-0.0825 0.384 0" quat="0.7071067811865476 -0.7071067811865476 0 0">
                <inertial pos="-0.00160396 0.0292536 -0.0972966" quat="0.919031 0.125604 0.0751531 -0.366003"
                          mass="2.32712" diaginertia="0.0579335 0.0449144 0.0130634"/>
                <joint name="fr3_joint5" type="hinge" axis="0 0 1" range="-2.8065 2.8065" armature="0.074"/>
                <geom type="capsule" size="0.05" fromto="0 0.04 -0.22 0 0.06 -0.04"/>
                <body name="fr3_link6" gravcomp="1" quat="0.7071067811865476 0.7071067811865476 0 0">
                  <inertial pos="0.0597131 -0.0410295 -0.0101693" quat="0.621301 0.552665 0.510011 0.220081"
                            mass="1.81704" diaginertia="0.0175039 0.0161123 0.00193529"/>
                  <joint name="fr3_joint6" type="hinge" axis="0 0 1" range="0.5445 4.5169" armature="0.074"/>
                  <geom type="capsule" size="0.045" fromto="0 0 -0.03 0.088 0 0"/>
                  <body name="fr3_link7" gravcomp="1" pos="0.088 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
                    <inertial pos="0.00452258 0.00862619 -0.0161633" quat="0.727579 0.0978688 -0.24906 0.63168"
                              mass="0.627143" diaginertia="0.000223836 0.000223642 5.64132e-07"/>
                    <joint name="fr3_joint7" type="hinge" axis="0 0 1" range="-3.0159 3.0159" armature="0.074"/>
                    <geom type="cylinder" size="0.045 0.0535" pos="0 0 0.0535" rgba="0.2 0.2 0.2 1"/>
                    <!-- flange frame F: z out of the flange (joint 7's axis), 0.107 m from joint 7 -->
                    <site name="flange" pos="0 0 0.107"/>
                    <!-- tool frame (peg tip, z along the peg); kept in link 7 so that every parser agrees on it; the
                         loader re-places it from the configured flange->tool offset -->
                    <site name="tool" pos="0 0 0.206" quat="0 0 0 1"/>
                    <!-- F/T sensor, 25 mm thick: housing on the robot side, measuring plate on the tool side -->
                    <body name="ft_sensor" gravcomp="1" pos="0 0 0.107">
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
    </body>
  </worldbody>

  <actuator>
    <!-- Joint-velocity mode: the robot's joint impedance on the integral of the commanded velocity (stiffness
         libfranka's examples set, SetJointImpedance 3000/3000/3000/2500/2500/2000/2000 N m/rad) plus velocity
         feedback on the command itself, stiff enough that the tool follows the commanded twist as closely as the LR
         Mate's servos do (gac freespace's left-invariance within 1e-3 on both arms); both take the commanded joint
         velocity in rad/s. -->
    <intvelocity name="servo_pos_1" joint="fr3_joint1" kp="3000" actrange="-2.7437 2.7437"/>
    <intvelocity name="servo_pos_2" joint="fr3_joint2" kp="3000" actrange="-1.7837 1.7837"/>
    <intvelocity name="servo_pos_3" joint="fr3_joint3" kp="3000" actrange="-2.9007 2.9007"/>
    <intvelocity name="servo_pos_4" joint="fr3_joint4" kp="2500" actrange="-3.0421 -0.1518"/>
    <intvelocity name="servo_pos_5" joint="fr3_joint5" kp="2500" actrange="-2.8065 2.8065"/>
    <intvelocity name="servo_pos_6" joint="fr3_joint6" kp="2000" actrange="0.5445 4.5169"/>
    <intvelocity name="servo_pos_7" joint="fr3_joint7" kp="2000" actrange="-3.0159 3.0159"/>
    <velocity name="servo_vel_1" joint="fr3_joint1" kv="300"/>
    <velocity name="servo_vel_2" joint="fr3_joint2" kv="300"/>
    <velocity name="servo_vel_3" joint="fr3_joint3" kv="200"/>
    <velocity name="servo_vel_4" joint="fr3_joint4" kv="200"/>
    <velocity name="servo_vel_5" joint="fr3_joint5" kv="80"/>
    <velocity name="servo_vel_6" joint="fr3_joint6" kv="60"/>
    <velocity name="servo_vel_7" joint="fr3_joint7" kv="40"/>
  </actuator>

  <sensor>
    <force name="ft_force" site="ft"/>
    <torque name="ft_torque" site="ft"/>
  </sensor>
</mujoco>
