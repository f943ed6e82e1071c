<!--
  A table-tennis racket for the Spinbot's E site: 0.25 kg with its centre of mass at E but a
  real rotational inertia (blade and handle), which breaks the point-mass assumption: about
  the vertical axis it adds Izz = 0.006 kg m^2 to joint 2's inertia, independent of q3.
  Diagonal inertia in the effector frame [kg m^2]: Ixx 0.004, Iyy 0.002, Izz 0.006.
-->
<mujoco model="racket">
  <compiler angle="radian"/>
  <worldbody>
    <body name="racket">
      <inertial pos="0 0 0" mass="0.25" diaginertia="0.004 0.002 0.006"/>
      <geom name="handle" type="capsule" fromto="0 0 0.05 0.1 0 0.05" size="0.012" mass="0"
            contype="0" conaffinity="0" rgba="0.55 0.35 0.2 1"/>
      <geom name="blade" type="cylinder" size="0.075 0.004" pos="0.18 0 0.05" zaxis="0 1 0"
            mass="0" contype="0" conaffinity="0" rgba="0.8 0.1 0.1 1"/>
      <site name="blade_center" pos="0.18 0 0.05" size="0.01"/>
    </body>
  </worldbody>
</mujoco>
