<mujoco model="thrower scene">
  <include file="thrower.xml"/>

  <statistic center="1 0 0" extent="4"/>
  <visual>
    <global offwidth="1920" offheight="1088"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.25 0.3 0.35" rgb2="0.18 0.22 0.26"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.05"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.45 0.6 0.75" rgb2="0.08 0.1 0.14"
             width="512" height="512"/>
    <texture name="wall" type="2d" builtin="checker" rgb1="0.62 0.65 0.68" rgb2="0.55 0.58 0.61"
             width="512" height="512"/>
    <material name="wall" texture="wall" texrepeat="10 6" specular="0" shininess="0"/>
  </asset>

  <worldbody>
    <light name="key" pos="1 -3 4" dir="0 0.6 -0.8" diffuse="0.7 0.7 0.7"/>
    <!-- floor well below the reachable workspace (the arm reaches 2 m below the shoulder): a
         floor just under the hand would catch every dropped ball within the 0.5 s of flight
         and make the reward flat over all weights that drop it (the course's toy has none) -->
    <geom name="floor" type="plane" size="8 3 0.05" pos="0 0 -8" material="grid"
          contype="1" conaffinity="1"/>
    <!-- a backdrop behind the arm's plane (visual only) so throws read well on video -->
    <geom name="backdrop" type="plane" size="7 4.5 0.05" pos="1 1.5 0" zaxis="0 -1 0"
          material="wall" contype="0" conaffinity="0"/>
    <!-- the target at (2, 1) from the shoulder: visual only -->
    <site name="target" pos="2 0 1" size="0.08" rgba="0.1 0.85 0.2 0.8"/>
    <camera name="side" pos="0.8 -6.5 0.2" xyaxes="1 0 0 0 0 1" fovy="50"/>
  </worldbody>
</mujoco>
