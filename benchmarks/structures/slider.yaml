# A mass on a spring that slides, no gravity (slider.xml): a slide joint, rigid, one mode at
# 1.0 Hz. The unknown is the slide's damping force as a function of the cart's speed.
output_dir: outputs/structures/slider
repeats: 2
trainer:
  max_epochs: 8
  accelerator: cpu
  devices: 1
  enable_progress_bar: false
  logger: false                  # config.yaml beside the model, where benchmarks read it
data:
  structure:
    mjcf: slider.xml
    joints: [slide]
    sensors: ["qvel:slide"]          # the cart's velocity; the file has no sensor
    initial: {qpos: {slide: 0.1}}    # released 0.1 m from rest; the file has no keyframe
    knots: [0.15, 0.3, 0.45, 0.6]    # cart speeds, m/s; the release peaks at 0.63
    lower: 0.05                      # f(v) >= 0.05 |v| N
    upper: 1.0                       # f(v) <= 1.0 |v| N
    duration: 10.0
    dt: 0.01
  features:
    window: 2.0                      # s: two periods of the 1.0 Hz mode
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
