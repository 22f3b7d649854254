# The suite's station: the built-in Space Station Freedom (gimbal damper, gravity-free orbit,
# four accelerometers), recorded 30 s after the slew, at the suite's small size.
output_dir: outputs/structures/station
repeats: 2
trainer:
  max_epochs: 8
  accelerator: cpu
  devices: 1
  enable_progress_bar: false
  logger: false                  # config.yaml beside the model, where benchmarks read it
data:
  structure:
    station:
      duration: 30.0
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
