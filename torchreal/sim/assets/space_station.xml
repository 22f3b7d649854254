<!--
  Phase I Space Station Freedom, after Gluck, Dai and Karplus (Fig. 4), as lumped flexible bodies.

  Axes: y along the truss (the alpha-gimbal axis), z along the solar-array wings, x out of their
  plane. All flexibility is about y: torsion of the central and outboard trusses and out-of-plane
  bending of the array wings, each a chain of rigid links on hinge joints with stiffness.
  Stiffness-proportional structural damping: joint damping = 0.0002 s x joint stiffness.
  Units: SI (kg, m, s, N m, rad). No gravity: the station floats free.

  The alpha gimbals (alpha_starboard, alpha_port) carry no spring: a servo slews them, then is
  switched off; torchreal adds the unknown damping torque as clamped actuators at compile time.
  Servo: alpha_*_servo_fb applies ctrl * (-kp q - kv qdot) (ctrl 1 on, 0 off);
  alpha_*_servo_ff applies the feed-forward kp q_ref + kv qdot_ref + J qddot_ref (J the
  outboard side's rigid inertia about the gimbal axis). kp = 2e+06 N m/rad,
  kv = 4e+05 N m s/rad (its RK4 step ratio kv h / I_gimbal is 0.8: a stiffer
  derivative gain makes the slew, hence the free decay, integrator-dependent).
-->
<mujoco model="space_station_freedom_phase1">
  <compiler angle="radian"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>
  <default>
    <joint type="hinge" axis="0 1 0"/>
    <default class="central_torsion">
      <joint stiffness="2.9e+08" damping="58000"/>
    </default>
    <default class="outboard_torsion">
      <joint stiffness="2.9e+07" damping="5800"/>
    </default>
    <default class="panel0">
      <joint stiffness="2.3e+06" damping="460"/>
    </default>
    <default class="panel1">
      <joint stiffness="580000" damping="116"/>
    </default>
    <default class="truss">
      <geom type="box" contype="0" conaffinity="0" rgba="0.7 0.7 0.75 1"/>
    </default>
    <default class="panel">
      <geom type="box" size="0.05 5 6" mass="500" contype="0" conaffinity="0" rgba="0.2 0.3 0.8 1"/>
    </default>
    <default class="servo_feedback">
      <general gaintype="affine" gainprm="0 -2e+06 -4e+05" ctrllimited="true" ctrlrange="0 1"/>
    </default>
  </default>
  <worldbody>
    <body name="central_core">
      <freejoint name="central_free"/>
      <geom class="truss" size="5 6 5" mass="80000"/>
      <!-- starboard: flexible central segment, alpha gimbal, flexible outboard body, solar arrays -->
      <body name="central_starboard" pos="0 6 0">
        <joint name="central_starboard_torsion" class="central_torsion"/>
        <geom class="truss" size="2 6 2" pos="0 6 0" mass="10000"/>
        <body name="starboard_outboard" pos="0 12 0">
          <joint name="alpha_starboard" type="hinge" axis="0 1 0"/>
          <geom class="truss" size="1.5 4 1.5" pos="0 4 0" mass="4000"/>
          <body name="starboard_outboard_tip" pos="0 8 0">
            <joint name="starboard_outboard_torsion" class="outboard_torsion"/>
            <geom class="truss" size="1.5 4 1.5" pos="0 4 0" mass="4000"/>
            <body name="starboard_array" pos="0 6 0">
              <geom class="truss" size="0.5 1 1.5" mass="500"/>
              <body name="starboard_upper_panel0" pos="0 0 1.5">
                <joint name="starboard_upper_panel0_bend" class="panel0"/>
                <geom class="panel" pos="0 0 6"/>
                <body name="starboard_upper_panel1" pos="0 0 12">
                  <joint name="starboard_upper_panel1_bend" class="panel1"/>
                  <geom class="panel" pos="0 0 6"/>
                  <site name="starboard_upper_accelerometer" pos="0 0 6"/>
                </body>
              </body>
              <body name="starboard_lower_panel0" pos="0 0 -1.5">
                <joint name="starboard_lower_panel0_bend" class="panel0"/>
                <geom class="panel" pos="0 0 -6"/>
                <body name="starboard_lower_panel1" pos="0 0 -12">
                  <joint name="starboard_lower_panel1_bend" class="panel1"/>
                  <geom class="panel" pos="0 0 -6"/>
                  <site name="starboard_lower_accelerometer" pos="0 0 -6"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <!-- port: flexible central segment, alpha gimbal, flexible outboard body, solar arrays -->
      <body name="central_port" pos="0 -6 0">
        <joint name="central_port_torsion" class="central_torsion"/>
        <geom class="truss" size="2 6 2" pos="0 -6 0" mass="10000"/>
        <body name="port_outboard" pos="0 -12 0">
          <joint name="alpha_port" type="hinge" axis="0 1 0"/>
          <geom class="truss" size="1.5 4 1.5" pos="0 -4 0" mass="4000"/>
          <body name="port_outboard_tip" pos="0 -8 0">
            <joint name="port_outboard_torsion" class="outboard_torsion"/>
            <geom class="truss" size="1.5 4 1.5" pos="0 -4 0" mass="4000"/>
            <body name="port_array" pos="0 -6 0">
              <geom class="truss" size="0.5 1 1.5" mass="500"/>
              <body name="port_upper_panel0" pos="0 0 1.5">
                <joint name="port_upper_panel0_bend" class="panel0"/>
                <geom class="panel" pos="0 0 6"/>
                <body name="port_upper_panel1" pos="0 0 12">
                  <joint name="port_upper_panel1_bend" class="panel1"/>
                  <geom class="panel" pos="0 0 6"/>
                  <site name="port_upper_accelerometer" pos="0 0 6"/>
                </body>
              </body>
              <body name="port_lower_panel0" pos="0 0 -1.5">
                <joint name="port_lower_panel0_bend" class="panel0"/>
                <geom class="panel" pos="0 0 -6"/>
                <body name="port_lower_panel1" pos="0 0 -12">
                  <joint name="port_lower_panel1_bend" class="panel1"/>
                  <geom class="panel" pos="0 0 -6"/>
                  <site name="port_lower_accelerometer" pos="0 0 -6"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="alpha_starboard_servo_ff" joint="alpha_starboard"/>
    <general name="alpha_starboard_servo_fb" class="servo_feedback" joint="alpha_starboard"/>
    <motor name="alpha_port_servo_ff" joint="alpha_port"/>
    <general name="alpha_port_servo_fb" class="servo_feedback" joint="alpha_port"/>
  </actuator>
  <sensor>
    <frameangacc name="starboard_upper_angacc" objtype="site" objname="starboard_upper_accelerometer"/>
    <frameangacc name="starboard_lower_angacc" objtype="site" objname="starboard_lower_accelerometer"/>
    <frameangacc name="port_upper_angacc" objtype="site" objname="port_upper_accelerometer"/>
    <frameangacc name="port_lower_angacc" objtype="site" objname="port_lower_accelerometer"/>
    <!-- Not part of the response: the gimbal rates the unknown sees (SpaceStation(sensors=...)). -->
    <jointvel name="alpha_starboard_rate" joint="alpha_starboard"/>
    <jointvel name="alpha_port_rate" joint="alpha_port"/>
  </sensor>
</mujoco>
