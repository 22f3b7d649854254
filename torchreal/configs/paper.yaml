# The paper's scale: the default station, p = 32 samples per region, classes from the default
# relative threshold, 64 test cases per set, 20 LVQ epochs.
output_dir: outputs/paper
repeats: 10
trainer:
  max_epochs: 20
  accelerator: cpu
  devices: 1
data:
  structure:
    station: {}            # the built-in Space Station Freedom with its default options
  samples_per_region: 32
  relative_threshold: 0.05
  num_test: 64
  cache_dir: outputs/cache
model:
  exemplars_per_class: 4
  lr: 0.05
  attract_epochs: 2
  copies: 4
