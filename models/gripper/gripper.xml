<!--
  A parallel gripper for the Spinbot's E site, modelled as a point mass: all of its 0.4 kg
  sits at its frame origin (mounted on E) with a negligible rotational inertia, so the rigid
  identification model stays exact with m2 -> m2 + 0.4 kg.
  Fingers are visual only (massless, no collision).
-->
<mujoco model="gripper">
  <compiler angle="radian"/>
  <worldbody>
    <body name="gripper">
      <inertial pos="0 0 0" mass="0.4" diaginertia="1e-12 1e-12 1e-12"/>
      <geom name="palm" type="box" size="0.03 0.05 0.015" pos="0.03 0 0.05" mass="0"
            contype="0" conaffinity="0" rgba="0.3 0.3 0.3 1"/>
      <geom name="finger_left" type="box" size="0.04 0.008 0.012" pos="0.09 0.04 0.05" mass="0"
            contype="0" conaffinity="0" rgba="0.6 0.6 0.6 1"/>
      <geom name="finger_right" type="box" size="0.04 0.008 0.012" pos="0.09 -0.04 0.05" mass="0"
            contype="0" conaffinity="0" rgba="0.6 0.6 0.6 1"/>
      <site name="grip_center" pos="0.1 0 0.05" size="0.01"/>
    </body>
  </worldbody>
</mujoco>
