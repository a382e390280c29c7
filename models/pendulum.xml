<!--
  A uniform-rod inverted pendulum on a cart's pivot (Quanser long / medium pendulum).
  Hinge axis 0 -1 0, so that theta > 0 tilts the rod towards -x: the sign convention of
  the thesis' A and B (eq. 2.22-2.24). theta = 0 is upright. The builder sets the mass,
  length, centre of mass (L / 2), inertia J_p about the centre of mass and pivot damping
  B_p from the scenario; values below are the long pendulum's.
  The rod does not collide: on the IP02 it swings in front of the track.
-->
<mujoco model="ip02_pendulum">
  <compiler angle="radian" autolimits="true"/>
  <asset>
    <material name="rod" rgba="0.85 0.55 0.10 1"/>
  </asset>
  <worldbody>
    <body name="pendulum">
      <joint name="hinge" type="hinge" axis="0 -1 0" damping="0.0024"/>
      <inertial pos="0 0 0.32065" mass="0.230" diaginertia="7.88e-3 7.88e-3 1e-7"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 0.6413" size="0.0064" material="rod" contype="0" conaffinity="0" mass="0"/>
      <site name="tip" pos="0 0 0.6413" size="0.008"/>
    </body>
  </worldbody>
  <sensor>
    <jointpos name="angle" joint="hinge"/>
    <jointvel name="angular_velocity" joint="hinge"/>
  </sensor>
</mujoco>
