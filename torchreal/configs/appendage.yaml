# Another structure: the deployable appendage shipped with torchreal
# (torchreal/sim/assets/appendage.xml; a 4-DOF boom and solar panel with an unknown nonlinear
# damper at its root hinge), released from a deflection and recorded 20 s at the tip.
# The same job as the paper config; data.structure, data.features and max_regions differ: at
# the relative threshold 0.05 alone the dichotomy splits this space into 260 classes.
output_dir: outputs/appendage
repeats: 10
trainer:
  max_epochs: 20
  accelerator: cpu
  devices: 1
data:
  structure:
    appendage: {}   # the packaged MJCF and its experiment (torchreal.sim.models.BUILTIN_STRUCTURES):
                    # the root hinge's damping, knots at root rates [0.11, 0.22, 0.33, 0.44] rad/s
                    # (the decay peaks at 0.41), bounds 0.2 |w| to 3.0 |w| N m, released from the
                    # keyframe `released`, 20 s at dt 0.01 s, recorded at the tip's tip_angacc
  features:
    window: 3.05                                  # s: two periods of the 0.656 Hz root mode
  samples_per_region: 32
  relative_threshold: 0.05
  max_regions: 16                                 # as many classes as the paper's station
  num_test: 64
  cache_dir: outputs/cache
model:
  fisher_cells: 1                                 # the projection fit on the cells of the cuts,
  num_components: 10                              # its ten leading directions, and the knot
  regression: 3                                   # values read off them (issue 16): the
  lr: 0.005                                       # exemplars start exact, LVQ at a small rate
  attract_epochs: 2
  copies: 4
