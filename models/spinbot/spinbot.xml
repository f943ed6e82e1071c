<!--
  Spinbot 2000 (Robot Learning, TU Darmstadt, homework 5.1): a prismatic-revolute-prismatic chain.

  q1  vertical slide along gravity (+z up)                      [m]
  q2  hinge about the vertical axis through the carriage        [rad]
  q3  horizontal slide: radial distance of E from the q2 axis   [m]

  Mass model ("SuperLight technology"): a point mass m1 at the second joint (body "carriage")
  and a point mass m2 at the end effector E (body "effector", site "E"). Point masses are
  written as inertials with a negligible rotational inertia (1e-12 kg m^2, MuJoCo needs > 0),
  so the inertia about the q2 axis is m2 q3^2 (+ the optional armature of joint q2).
  The "turntable" body only carries the hinge; MuJoCo requires a moving body to have mass,
  so it has 1e-12 kg, below anything the tools can resolve.

  Python reads m1, m2, g, damping, friction and armature from the compiled model: this file is
  the single source of truth for them.

  Actuators u1, u2, u3 are the joint forces. Each is an affine "general" actuator
      u = ctrl - kp * q - kv * qd
  so a PD controller with gravity compensation runs inside the physics step
  (ctrl = kp q_des + kv qd_des + g_comp) and mujoco's batched rollouts need no Python in the
  loop. With kp = kv = 0 (spinbot.model overrides) it is a plain force motor.

  Timing: the physics timestep is the 2 ms logging period of the homework (500 Hz); the
  logger records one sample per step. See README.md.
-->
<mujoco model="spinbot">
  <compiler angle="radian" autolimits="true"/>

  <!-- implicitfast integrates the PD's velocity feedback implicitly (stable at 2 ms). -->
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <default class="spinbot">
      <!-- solreffriction: Coulomb friction reaches its full value once |qd| > |qdd| * 0.002 s
           (MuJoCo regularizes dry friction near zero velocity; 0.004 s = 2 timesteps) -->
      <joint damping="0" frictionloss="0" armature="0" solreffriction="0.004 1"/>
      <geom contype="0" conaffinity="0" mass="0" group="1"/>
      <general biastype="affine" ctrllimited="false"/>
      <default class="visual_link">
        <geom type="capsule" size="0.02" rgba="0.55 0.6 0.65 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Fixed vertical column that guides q1. -->
    <geom name="column" class="visual_link" type="cylinder" fromto="0 0 -0.6 0 0 1.6"
          size="0.03" rgba="0.3 0.3 0.35 1"/>
    <body name="carriage" childclass="spinbot" pos="0 0 0.5">
      <joint name="q1" type="slide" axis="0 0 1" range="-0.5 0.5"/>
      <!-- point mass m1 at the second joint -->
      <inertial pos="0 0 0" mass="1.0" diaginertia="1e-12 1e-12 1e-12"/>
      <geom name="carriage_geom" type="box" size="0.06 0.06 0.04" rgba="0.85 0.45 0.15 1"/>
      <site name="joint2" pos="0 0 0" size="0.01"/>
      <body name="turntable">
        <joint name="q2" type="hinge" axis="0 0 1" range="-1.6 1.6"/>
        <inertial pos="0 0 0" mass="1e-12" diaginertia="1e-12 1e-12 1e-12"/>
        <geom name="turntable_geom" type="cylinder" size="0.05 0.01" pos="0 0 0.05"
              rgba="0.2 0.5 0.8 1"/>
        <geom name="rail" class="visual_link" fromto="0 0 0.05 1.0 0 0.05" size="0.012"/>
        <!-- q3 reads the radial distance of E: ref = the body's offset from the q2 axis, so the
             reference pose (qpos0, used by MuJoCo for constraint scaling) has q3 = 0.5, not 0 -->
        <body name="effector" pos="0.5 0 0">
          <joint name="q3" type="slide" axis="1 0 0" range="0.1 1.0" ref="0.5"/>
          <!-- point mass m2 at the end effector E -->
          <inertial pos="0 0 0" mass="1.5" diaginertia="1e-12 1e-12 1e-12"/>
          <geom name="effector_geom" type="sphere" size="0.04" pos="0 0 0.05"
                rgba="0.9 0.2 0.2 1"/>
          <site name="E" pos="0 0 0" size="0.015"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- u = ctrl + biasprm[1] q + biasprm[2] qd; gains match spinbot.model.DEFAULT_GAINS -->
    <general name="u1" class="spinbot" joint="q1" biasprm="0 -1000 -100"/>
    <general name="u2" class="spinbot" joint="q2" biasprm="0 -200 -18"/>
    <general name="u3" class="spinbot" joint="q3" biasprm="0 -1000 -77"/>
  </actuator>

  <sensor>
    <jointpos name="q1_pos" joint="q1"/>
    <jointpos name="q2_pos" joint="q2"/>
    <jointpos name="q3_pos" joint="q3"/>
    <jointvel name="q1_vel" joint="q1"/>
    <jointvel name="q2_vel" joint="q2"/>
    <jointvel name="q3_vel" joint="q3"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.5" ctrl="24.525 0 500"/>
  </keyframe>
</mujoco>
