<mujoco model="gripper scene">
  <!-- the gripper on its own, fixed in the world, for inspection; it is used mounted at the
       Spinbot's site E (the command spinbot generate with the end-effector option set to gripper) -->
  <include file="gripper.xml"/>

  <statistic center="0.1 0 0.05" extent="0.5"/>

  <visual>
    <global azimuth="120" elevation="-25"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.5 -0.5 1.5" dir="-0.3 0.3 -1" diffuse="0.7 0.7 0.7"/>
    <geom name="floor" type="plane" size="0.5 0.5 0.05" pos="0 0 -0.02" material="grid"
          contype="0" conaffinity="0"/>
    <camera name="side" pos="0.6 -0.6 0.4" xyaxes="0.707 0.707 0 -0.35 0.35 0.87"/>
  </worldbody>
</mujoco>
