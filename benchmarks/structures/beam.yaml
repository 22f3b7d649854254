# A flexible beam of four hinged links (beam.xml), no gravity: one unknown damper shared by the
# two root hinges j1 and j2, the tip hinge's rate recorded; bending modes at 2.75 and 7.5 Hz.
output_dir: outputs/structures/beam
repeats: 2
trainer:
  max_epochs: 8
  accelerator: cpu
  devices: 1
  enable_progress_bar: false
  logger: false                  # config.yaml beside the model, where benchmarks read it
data:
  structure:
    mjcf: beam.xml
    joints: [j1, j2]                 # one unknown damping law at both root hinges
    sensors: ["qvel:j4"]             # the tip hinge's rate; the file has no sensor
    initial: {qpos: {j1: 0.05, j2: 0.05, j3: 0.05, j4: 0.05}}   # bent, released from rest
    knots: [0.2, 0.4, 0.6, 0.8]      # hinge rates, rad/s; the root hinges peak at about 0.95
    lower: 0.01                      # f(w) >= 0.01 |w| N m
    upper: 0.5                       # f(w) <= 0.5 |w| N m
    duration: 8.0
    dt: 0.005
    substeps: 4                      # the smooth test curves are steep for these light links
  features:
    window: 0.73                     # s: two periods of the 2.75 Hz first bending mode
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
