# Your own structure: the deployable appendage shipped with torchreal
# (torchreal/sim/assets/appendage.xml; a 4-DOF boom and solar panel with an unknown nonlinear
# damper at its root hinge), released from a deflection and recorded 20 s at the tip.
# The same job as configs/paper.yaml; data.structure, data.features and max_regions differ: at
# the relative threshold 0.05 alone the dichotomy splits this space into 260 classes.
output_dir: outputs/appendage
repeats: 10
trainer:
  max_epochs: 20
  accelerator: cpu
  devices: 1
data:
  structure:
    mjcf: ../torchreal/sim/assets/appendage.xml   # relative to this file
    joints: [root]
    sensors: [tip_angacc]
    knots: [0.11, 0.22, 0.33, 0.44]               # root rates, rad/s; the decay peaks at 0.41
    lower: 0.2                                    # f(w) >= 0.2 |w| N m (w in rad/s)
    upper: 3.0                                    # f(w) <= 3.0 |w| N m
    keyframe: released
    duration: 20.0                                # s
    dt: 0.01                                      # s
    unknown: damping
  features:
    window: 3.05                                  # s: two periods of the 0.656 Hz root mode
  samples_per_region: 32
  relative_threshold: 0.05
  max_regions: 16                                 # as many classes as the paper's station
  num_test: 64
  cache_dir: outputs/cache
model:
  exemplars_per_class: 4
  lr: 0.05
  attract_epochs: 2
  copies: 4
