# Options of torchreal.sim.SpaceStation used by scripts/simulate.py (--config).
# The defaults of the paper's experiment; every key is a SpaceStation keyword.
knots: [0.00015, 0.0003, 0.00045, 0.0006]   # gimbal rates, rad/s
slew_angle: 0.2617993877991494              # 15 degrees, rad
slew_duration: 12.0                         # s
damping_bounds: [2000.0, 20000.0]           # N m s/rad: lower and upper viscous lines
duration: 50.0                              # s recorded after the servo is switched off
dt: 0.01                                    # s between samples
integrator: RK4
substeps: 1
