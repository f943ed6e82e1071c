<mujoco model="spinbot scene">
  <include file="spinbot.xml"/>

  <statistic center="0.4 0 0.5" extent="1.6"/>

  <visual>
    <global offwidth="1920" offheight="1088" azimuth="120" elevation="-20"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="4 4" reflectance="0.1"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.45 0.6 0.75" rgb2="0.08 0.1 0.14"
             width="512" height="512"/>
  </asset>

  <worldbody>
    <light name="key" pos="1 -1 3" dir="-0.3 0.3 -1" diffuse="0.7 0.7 0.7"/>
    <geom name="floor" type="plane" size="2 2 0.05" pos="0 0 -0.6" material="grid"
          contype="0" conaffinity="0"/>
    <camera name="side" pos="2.4 -2.4 1.6" xyaxes="0.707 0.707 0 -0.25 0.25 0.935"/>
    <camera name="top" pos="0 0 3.5" xyaxes="1 0 0 0 1 0"/>
  </worldbody>
</mujoco>
