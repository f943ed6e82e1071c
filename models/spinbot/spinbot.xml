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

  Python reads m1, m2, g, damping, friction, armature and the controller's gains from the
  compiled model: this file is the single source of truth for them.

  Actuators q1, q2, q3 (named after their joints) are plain joint-force motors, u = ctrl.
  The tracking controller (spinbot.controller) is digital: once per control period it computes
      u = kp (q_des - q) + kd (qd_des - qd) + [(m1 + m2) g, 0, 0]
  from the sampled state and holds it (zero-order hold) until the next sample. Its gains are
  the custom numerics "kp" and "kd" below [N/m, N m/rad, N/m] and [N s/m, N m s/rad, N s/m].

  Timing: the physics timestep is the 2 ms control and logging period of the homework
  (500 Hz). With the torque constant over the period the rigid body is not stiff, and one
  RK4 step per period is converged (see README.md for the study).
-->
<mujoco model="spinbot">
  <compiler angle="radian" autolimits="true"/>

  <!-- RK4: one step per 2 ms control period integrates the rigid body under the held torque
       to within 1e-10 m of a 10x finer run (README.md, "Convergence"). -->
  <option timestep="0.002" integrator="RK4" gravity="0 0 -9.81"/>

  <!-- userdata: the inputs of the digital PD's zero-order hold inside the step
       (spinbot/zoh.py): a flag, the feedforward, kp and kd per joint; zero and unused
       otherwise -->
  <size nuserdata="10"/>

  <custom>
    <!-- gains of the 500 Hz digital PD; stable and damped over the whole q3 range: at
         q3 = 0.1 m, kd2 T / (m2 q3^2) = 0.93 < 1 (README.md, "Controller") -->
    <numeric name="kp" data="1000 30 1000"/>
    <numeric name="kd" data="100 7 77"/>
  </custom>

  <default>
    <default class="spinbot">
      <!-- solreffriction: Coulomb friction reaches its full value once |qd| > |qdd| * 0.002 s
           (MuJoCo regularizes dry friction near zero velocity; 0.004 s = 2 timesteps) -->
      <joint damping="0" frictionloss="0" armature="0" solreffriction="0.004 1"/>
      <geom contype="0" conaffinity="0" mass="0" group="1"/>
      <motor ctrllimited="false"/>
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
    <!-- joint-force motors u = ctrl [N, N m, N], driven by the digital controller -->
    <motor name="q1" class="spinbot" joint="q1"/>
    <motor name="q2" class="spinbot" joint="q2"/>
    <motor name="q3" class="spinbot" joint="q3"/>
  </actuator>

  <sensor>
    <jointpos name="q1_pos" joint="q1"/>
    <jointpos name="q2_pos" joint="q2"/>
    <jointpos name="q3_pos" joint="q3"/>
    <jointvel name="q1_vel" joint="q1"/>
    <jointvel name="q2_vel" joint="q2"/>
    <jointvel name="q3_vel" joint="q3"/>
    <!-- linear acceleration of E (world frame, + the gravity offset, as an accelerometer reads);
         sensors are evaluated at the start of each step, so this is the acceleration at the
         sample instant under the held torque: spinbot.simulator maps it to the joints' qdd -->
    <framelinacc name="E_acc" objtype="site" objname="E"/>
  </sensor>

  <keyframe>
    <!-- at rest with E 0.5 m from the axis; ctrl holds the pose: u1 = (m1 + m2) g carries the
         weight (q2 and q3 need no force at rest) -->
    <key name="home" qpos="0 0 0.5" ctrl="24.525 0 0"/>
  </keyframe>
</mujoco>
