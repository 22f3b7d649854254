<!-- A mass on a spring, sliding without gravity: one slide joint, rigid, a single mode.
     Written for benchmarks/structures.py; no sensor and no keyframe (the config names both). -->
<mujoco model="slider">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="cart" pos="0 0 0">
      <joint name="slide" type="slide" axis="1 0 0" stiffness="40" damping="0.01"/>
      <geom name="cart" type="box" size="0.1 0.1 0.1" mass="1"/>
    </body>
  </worldbody>
</mujoco>
