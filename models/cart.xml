<!--
  One Quanser IP02 cart on the track: a slide joint along x, a box body that collides
  with the end stops and the other carts, and its DC motor as MuJoCo 4's dcmotor
  actuator with voltage input (docs/platform.md). The builder overwrites every
  number here from the scenario's parameters; the values below are the thesis defaults.
    gear       = K_g / r_mp          = 584.25 rad/m
    resistance = R_m                 = 2.6 ohm
    motorconst = K_t K_m             = 7.68e-3 7.68e-3
    armature   = J_m                 = 3.9e-7 kg m^2 (0.1331 kg at the cart)
    damping    = B_eq (joint)        = 4.3 N s/m
  Site "pivot" is where a pendulum is attached (in front of the rail, so it can swing
  freely); site "cable" is where the umbilical cable leaves the cart.
-->
<mujoco model="ip02_cart">
  <compiler angle="radian" autolimits="true"/>
  <asset>
    <material name="cart" rgba="0.12 0.35 0.70 1"/>
  </asset>
  <worldbody>
    <body name="cart" pos="0 0 0.04">
      <joint name="slide" type="slide" axis="1 0 0" damping="4.3"/>
      <geom name="body" type="box" size="0.05 0.04 0.035" mass="0.507" material="cart" contype="1" conaffinity="1"/>
      <site name="pivot" pos="0 -0.06 0.01" size="0.006"/>
      <site name="cable" pos="0 0.04 0.035" size="0.004"/>
    </body>
  </worldbody>
  <actuator>
    <dcmotor name="motor" joint="slide" gear="584.2519685" resistance="2.6" motorconst="7.68e-3 7.68e-3"
             armature="3.9e-7" ctrlrange="-10 10"/>
  </actuator>
  <sensor>
    <jointpos name="position" joint="slide"/>
    <jointvel name="velocity" joint="slide"/>
  </sensor>
</mujoco>
