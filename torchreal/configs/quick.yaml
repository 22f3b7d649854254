# The same pipeline, smaller: 12 samples per region and at most 8 classes, 30 s records,
# 32 test cases, 8 LVQ epochs. About 2 minutes on 2 cores.
output_dir: outputs/quick
repeats: 4
trainer:
  max_epochs: 8
  accelerator: cpu
  devices: 1
data:
  structure:
    station:
      duration: 30.0
  samples_per_region: 12
  relative_threshold: 0.05
  max_regions: 8
  num_test: 32
  cache_dir: outputs/cache
model:
  exemplars_per_class: 3
  copies: 2
