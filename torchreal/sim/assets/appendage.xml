<!--
  A deployable spacecraft appendage (a boom carrying a solar panel) as lumped flexible bodies:
  a second structure to train the classifier on, beside the space station.

  Axes: x along the boom, y the hinge axis of every joint, z out of the panel's plane. The bus is
  massive, so the appendage hangs from the world. No gravity. Units: SI (kg, m, s, N m, rad).
  Four rigid bodies on four hinges (nv = 4): boom_root (0.5 m, 4 kg: root fitting, hinge drive,
  inboard boom) on the root hinge, boom_mid (0.5 m, 2 kg), boom_outer (0.5 m, 0.5 kg) and the
  panel (0.6 m x 0.8 m, 0.6 kg) on the bending hinges bend1-bend3. Rigid inertia about the root
  4.28 kg m^2. Bending hinges: stiffness-proportional damping, damping = 0.005 s x stiffness, which
  damps the lumping's upper modes; the root hinge's own damping, 0.002 N m s/rad, is 1 % of the
  lower bound's slope. torchreal adds the unknown damping torque at the root as clamped actuators.

  Keyframe "released": at rest in the shape of the fundamental mode (root 0.1 rad), so the free
  decay is mostly that mode. The response is the tip's angular acceleration about y.

  Measured with torchreal (knots np.linspace(0, 0.44, 5)[1:] = 0.11, 0.22, 0.33, 0.44 rad/s,
  bounds 0.2 w <= f(w) <= 3.0 w N m, 20 s at dt = 0.01, RK4):
  - modes about the keyframe: 0.656, 3.57, 11.1, 18.9 Hz. The 0.656 Hz mode holds 91 % of its
    strain energy in the root spring; the root's participation in it is 0.192 /(kg m^2).
  - damping ratio of the 0.656 Hz mode: 0.10 % structural alone, 0.57 % at the lower bound
    (82 % of it from the unknown), 7.1 % at the upper bound (99 %). Modes 2-4: 5.2 %, 17 %, 30 %
    structural.
  - end/peak ratio (largest |response| over the last 2 s over that over the first 2 s): 0.64 at
    the lower bound, 0.0043 at the upper, a factor of 146; 0.055 at the mid line 1.6 w.
    Peak tip angular acceleration 2.3-2.5 rad/s^2.
  - peak root rate during the decay: 0.409 rad/s at the lower bound, the largest over the
    parameter box's 16 vertices, 93 % of the last knot.
  - RK4 step ratio (Structure.step_ratio): 0.060 at the upper bound, at most 0.23 over the box
    (zig-zags such as [lower, upper, lower, upper]).
  - RK4 at dt = 0.01 against 10 substeps, relative error after 1 s: 1e-6 to 1e-5 on the bound
    lines; median 5.8e-4, largest 1.4e-3 over 50 uniform samples of the box; 1.6e-3 on the
    zig-zags, whose kinks excite the 11 and 19 Hz modes that RK4 at 0.01 s resolves poorly.
  - log-power window for the features: two periods of the 0.656 Hz mode, 3.05 s (305 samples).
-->
<mujoco model="deployable_appendage">
  <compiler angle="radian"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>
  <default>
    <joint type="hinge" axis="0 1 0"/>
    <geom contype="0" conaffinity="0"/>
    <default class="boom">
      <geom type="capsule" size="0.03" rgba="0.7 0.7 0.75 1"/>
    </default>
  </default>
  <worldbody>
    <!-- The bus: massive, so the appendage hangs from the world. -->
    <geom name="bus" type="box" size="0.3 0.5 0.5" pos="-0.3 0 0" rgba="0.8 0.7 0.3 1"/>
    <body name="boom_root">
      <joint name="root" stiffness="80" damping="0.002"/>
      <geom class="boom" fromto="0 0 0 0.5 0 0" mass="4"/>
      <body name="boom_mid" pos="0.5 0 0">
        <joint name="bend1" stiffness="400" damping="2"/>
        <geom class="boom" fromto="0 0 0 0.5 0 0" mass="2"/>
        <body name="boom_outer" pos="0.5 0 0">
          <joint name="bend2" stiffness="150" damping="0.75"/>
          <geom class="boom" fromto="0 0 0 0.5 0 0" mass="0.5"/>
          <body name="panel" pos="0.5 0 0">
            <joint name="bend3" stiffness="75" damping="0.375"/>
            <geom type="box" size="0.3 0.4 0.01" pos="0.3 0 0" mass="0.6" rgba="0.2 0.3 0.8 1"/>
            <site name="tip" pos="0.6 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <sensor>
    <frameangacc name="tip_angacc" objtype="site" objname="tip"/>
    <jointvel name="root_rate" joint="root"/>
  </sensor>
  <keyframe>
    <key name="released" qpos="0.1 0.0111 0.0137 0.009"/>
  </keyframe>
</mujoco>
