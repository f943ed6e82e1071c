<!--
  Thrower: a planar 2-link arm in the x-z plane that throws a ball (Robot Learning hw 5.3).

  Angle convention of the course: q = 0 points straight up; hinges turn about +y, so the
  end effector relative to the shoulder is
      x = l1 sin q1 + l2 sin(q1 + q2),   z = l1 cos q1 + l2 cos(q1 + q2).
  Links: 1 m, 1 kg each, mass spread uniformly along the link (thin capsules, radius 0.03 m;
  MuJoCo computes the inertia from the geom). The shoulder is at the world origin.
  Initial posture (-pi, 0): hanging straight down, at rest (keyframe "home").

  Ball: a 0.1 kg sphere (radius 0.04 m), a free body held at the end effector by the weld
  equality "hold" until the release (eq_active switched off by the rollout at t = 0.5 s).

  Actuators "shoulder", "elbow" (named after their joints): affine PD torques
  tau = ctrl - kp q - kd qd  (kp = 1400, kd = 2 sqrt(1400) = 74.83), so the controller runs
  inside the physics step; thrower.task sets ctrl = kp q_des + kd qd_des, held over each 0.01 s
  control step. Gravity compensation of the arm is the links' gravcomp (thrower.task can
  override it, and every other value here, through MjSpec: ThrowConfig fields left at None
  mean "this file's value").

  Timing: control and logging at 100 Hz (0.01 s, the DMP's period); physics timestep 0.0025 s
  (4 substeps). thrower.task's default physics ("accurate") extrapolates the states of this run
  and one at 0.005 s (Richardson), re-simulates the 40 ms before the release with RK4 and flies
  the ball in closed form; see README.md for the study against the converged reference.
-->
<mujoco model="thrower">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0025" integrator="implicitfast" gravity="0 0 -9.81">
    <!-- one small constraint island at most (the weld): skip island discovery, ~10% faster -->
    <flag island="disable"/>
  </option>

  <default>
    <default class="thrower">
      <joint type="hinge" axis="0 1 0" damping="0" armature="0"/>
      <geom type="capsule" size="0.03" contype="0" conaffinity="0" rgba="0.3 0.45 0.7 1"/>
      <general biastype="affine" ctrllimited="false" gainprm="1"/>
    </default>
  </default>

  <worldbody>
    <site name="shoulder_site" pos="0 0 0" size="0.05" rgba="0.2 0.2 0.2 1"/>
    <body name="upper_arm" childclass="thrower" gravcomp="1">
      <joint name="shoulder"/>
      <geom name="upper_arm_geom" fromto="0 0 0 0 0 1" mass="1"/>
      <body name="forearm" pos="0 0 1" gravcomp="1">
        <joint name="elbow"/>
        <geom name="forearm_geom" fromto="0 0 0 0 0 1" mass="1" rgba="0.35 0.55 0.8 1"/>
        <site name="hand" pos="0 0 1" size="0.02" rgba="0.9 0.9 0.2 1"/>
      </body>
    </body>
    <body name="ball" pos="0 0 -2">
      <freejoint name="ball"/>
      <geom name="ball_geom" type="sphere" size="0.04" mass="0.1" rgba="0.95 0.3 0.1 1"
            contype="1" conaffinity="1"/>
    </body>
  </worldbody>

  <equality>
    <!-- ball held at the hand; the rollout switches it off at the release. solref 0.01 s
         stiffens the soft weld: the ball lags the hand by under about 1 cm in fast swings
         (tested), 3 cm with the default 0.02 s. MuJoCo clamps the time constant to at least
         two timesteps, so timesteps up to 0.005 s (2 substeps) keep this same weld -->
    <weld name="hold" body1="forearm" body2="ball" relpose="0 0 1 1 0 0 0" solref="0.01 1"/>
  </equality>

  <actuator>
    <!-- named after their joints; kd = 2 sqrt(kp) (critical damping of a unit inertia) -->
    <general name="shoulder" class="thrower" joint="shoulder" biasprm="0 -1400 -74.83314773547883"/>
    <general name="elbow" class="thrower" joint="elbow" biasprm="0 -1400 -74.83314773547883"/>
  </actuator>

  <keyframe>
    <!-- hanging straight down, at rest: the ball in the hand with the hand's orientation (the
         weld's relpose: turned by -pi about y), 0.11 mm below it, where the soft weld carries
         its weight. The PD actuators push with ctrl - kp q - kd qd, so the pose holds only with
         ctrl = kp q_home = (1400 * -pi, 0): without it the shoulder would push with 4,398 N m.
         (thrower.task rewrites this ctrl when it overrides kp.) -->
    <key name="home" qpos="-3.141592653589793 0  0 0 -2.000110722792  0 0 -1 0" ctrl="-4398.229715025710 0"/>
  </keyframe>
</mujoco>
