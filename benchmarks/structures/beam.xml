<!-- A flexible cantilever beam: four 2 kg links joined by hinges with springs, no gravity.
     Written for benchmarks/structures.py; the config puts one unknown damper on the two root
     hinges. No sensor and no keyframe (the config names both). -->
<mujoco model="beam">
  <option timestep="0.005" integrator="RK4" gravity="0 0 0"/>
  <default>
    <geom contype="0" conaffinity="0" type="capsule" size="0.02"/>
    <joint type="hinge" axis="0 1 0" stiffness="30" damping="0.002"/>
  </default>
  <worldbody>
    <body name="link1" pos="0 0 0">
      <joint name="j1"/>
      <geom fromto="0 0 0 0.25 0 0" mass="2"/>
      <body name="link2" pos="0.25 0 0">
        <joint name="j2"/>
        <geom fromto="0 0 0 0.25 0 0" mass="2"/>
        <body name="link3" pos="0.25 0 0">
          <joint name="j3"/>
          <geom fromto="0 0 0 0.25 0 0" mass="2"/>
          <body name="link4" pos="0.25 0 0">
            <joint name="j4"/>
            <geom fromto="0 0 0 0.25 0 0" mass="2"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
