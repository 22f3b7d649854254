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
  samples_per_region: 16
  relative_threshold: 0.05
  max_regions: 8
  num_test: 32
  cache_dir: outputs/cache
model:
  exemplars_per_class: 3
  copies: 2
