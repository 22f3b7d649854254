<!-- A pendulum whose only restoring torque is gravity's: a pole and a bob hung from the world.
     Written for benchmarks/structures.py; no sensor and no keyframe (the config names both). -->
<mujoco model="pendulum">
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.81"/>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="pole" pos="0 0 2">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.002"/>
      <geom name="pole" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" mass="0.1"/>
      <geom name="bob" type="sphere" pos="0 0 -0.5" size="0.05" mass="1"/>
    </body>
  </worldbody>
</mujoco>
