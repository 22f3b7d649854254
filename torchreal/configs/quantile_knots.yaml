# The paper's scale with the knots at quantiles of the free decay's gimbal rate
# (benchmarks/knots.py: each of the first four segments holds about 24 % of the decay's time,
# 5 % lies past the last knot), against the default knots evenly spaced on (0, 6e-4] rad/s,
# below the first of which the decay spends 90 % of its time. Compared in docs/reproduction.md.
output_dir: outputs/quantile_knots
repeats: 10
trainer:
  max_epochs: 20
  accelerator: cpu
  devices: 1
data:
  structure:
    station:
      knots: [1.21e-5, 3.09e-5, 7.11e-5, 1.95e-4]
  samples_per_region: 32
  relative_threshold: 0.05
  num_test: 64
  cache_dir: outputs/cache
model:
  exemplars_per_class: 4
  lr: 0.05
  attract_epochs: 2
  copies: 4
