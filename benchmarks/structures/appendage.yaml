# The suite's appendage: the built-in deployable boom and panel (four hinges, one unknown at the
# root, a rigid panel on a flexible boom), at the suite's small size.
output_dir: outputs/structures/appendage
repeats: 2
trainer:
  max_epochs: 8
  accelerator: cpu
  devices: 1
  enable_progress_bar: false
  logger: false                  # config.yaml beside the model, where benchmarks read it
data:
  structure:
    appendage: {}
  features:
    window: 3.05                 # s: two periods of the 0.656 Hz root mode
  samples_per_region: 16
  relative_threshold: 0.05
  max_regions: 8
  num_test: 32
  cache_dir: outputs/cache
model:
  exemplars_per_class: 3
  copies: 2
