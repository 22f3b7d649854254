# A pendulum that gravity swings (pendulum.xml): a hinge, rigid, its only restoring torque
# gravity's (0.70 Hz). The unknown is the hinge's damping torque as a function of its rate.
output_dir: outputs/structures/pendulum
repeats: 2
trainer:
  max_epochs: 8
  accelerator: cpu
  devices: 1
  enable_progress_bar: false
  logger: false                  # config.yaml beside the model, where benchmarks read it
data:
  structure:
    mjcf: pendulum.xml
    joints: [hinge]
    sensors: ["qacc:hinge"]          # the pole's angular acceleration; the file has no sensor
    initial: {qpos: {hinge: 0.5}}    # released 0.5 rad off the vertical
    knots: [0.4, 0.8, 1.2, 1.6]      # rad/s; the swing peaks at about 2
    lower: 0.005                     # f(w) >= 0.005 |w| N m
    upper: 0.3                       # f(w) <= 0.3 |w| N m
    duration: 10.0
    dt: 0.01
  features:
    window: 2.86                     # s: two periods of the 0.70 Hz swing
  samples_per_region: 192          # the dichotomy's samples: the classifier's training set
  relative_threshold: 0.05
  max_regions: 8
  num_test: 128                  # test cases: one is 0.8 points (of 32, one was 3.1)
  cache_dir: outputs/cache
model:
  fisher_cells: 1                # the projection fit on the cells of the cuts (issue 16)
  num_components: 16             # its sixteen leading directions
  waveform_components: 32        # the record's 32 leading waveform components beside its
                                 # log-power features (issue 16)
  regression: 3                  # the knot values read off them, a cubic (issue 16)
  lr: 0.005                      # LVQ from the grid exemplars, which are exact already
  shrinkage: {noise_aware: 1.0e-5}
  copies: 2
