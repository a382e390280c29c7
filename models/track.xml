<!--
  The 102 cm IP02 track (thesis Sec. 2.5): a rail between two end stops that the carts
  physically hit. Carts are attached in code (mjbench/platform/builder.py) at frames
  placed along the rail; the builder also sets the physics options from the scenario.
  Collision groups: contype/conaffinity bit 1 = carts and stops. The rail and floor
  are visual only.
-->
<mujoco model="ip02_track">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.79"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.20 0.22 0.25" rgb2="0.26 0.28 0.31" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
    <material name="rail" rgba="0.55 0.57 0.60 1"/>
    <material name="stop" rgba="0.15 0.15 0.15 1"/>
  </asset>
  <worldbody>
    <light name="key" pos="0 -1.5 2.5" dir="0 0.5 -1"/>
    <geom name="floor" type="plane" size="2 1 0.05" pos="0 0 -0.05" material="grid" contype="0" conaffinity="0"/>
    <!-- rail: half-length is set by the builder to track_length / 2 -->
    <geom name="rail" type="box" size="0.51 0.02 0.01" pos="0 0 -0.01" material="rail" contype="0" conaffinity="0"/>
    <!-- end stops: inner faces at +/- track_length / 2 (set by the builder) -->
    <geom name="stop_left" type="box" size="0.01 0.04 0.04" pos="-0.52 0 0.04" material="stop" contype="1" conaffinity="1"/>
    <geom name="stop_right" type="box" size="0.01 0.04 0.04" pos="0.52 0 0.04" material="stop" contype="1" conaffinity="1"/>
    <camera name="track" pos="0 -2.2 0.45" xyaxes="1 0 0 0 0.2 1" fovy="40"/>
  </worldbody>
</mujoco>
