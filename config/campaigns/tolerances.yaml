# Tolerances as built, on the scan duty: every inertia, damping and stiffness of the
# default gimbal and the stabilization gains spread about their design values, the
# motors' limit somewhat below nominal. ./irst montecarlo tolerances
campaign:
  scenario: scan
  samples: 10000
  seed: 1
  duration: 10.0            # simulated s of each sample (the scan's 20 s: 2x the time)
  chunk: 2500               # samples per task: larger runs faster (numpy per call), smaller resumes finer
  worst: {metric: los_rms_pitch, count: 10}
parameters:
  # Inertias: 5 % standard deviation, truncated at +-15 % (a factor on the design value).
  gimbal.I3A: {distribution: normal, mean: 1.0, std: 0.05, bounds: [0.85, 1.15], relative: true}
  gimbal.I1B: {distribution: normal, mean: 1.0, std: 0.05, bounds: [0.85, 1.15], relative: true}
  gimbal.I2B: {distribution: normal, mean: 1.0, std: 0.05, bounds: [0.85, 1.15], relative: true}
  gimbal.I3B: {distribution: normal, mean: 1.0, std: 0.05, bounds: [0.85, 1.15], relative: true}
  gimbal.I1C: {distribution: normal, mean: 1.0, std: 0.05, bounds: [0.85, 1.15], relative: true}
  gimbal.I2C: {distribution: normal, mean: 1.0, std: 0.05, bounds: [0.85, 1.15], relative: true}
  gimbal.I3C: {distribution: normal, mean: 1.0, std: 0.05, bounds: [0.85, 1.15], relative: true}
  # Bearing damping +-30 %, stiffness 10 %.
  gimbal.c1: {distribution: uniform, low: 0.7, high: 1.3, relative: true}
  gimbal.c2: {distribution: uniform, low: 0.7, high: 1.3, relative: true}
  gimbal.c3: {distribution: uniform, low: 0.7, high: 1.3, relative: true}
  gimbal.k2: {distribution: normal, mean: 1.0, std: 0.1, bounds: [0.5, 1.5], relative: true}
  gimbal.k3: {distribution: normal, mean: 1.0, std: 0.1, bounds: [0.5, 1.5], relative: true}
  # The stabilization loops' gains as tuned on the bench, 10 %.
  pitch_controller.kp: {distribution: normal, mean: 1.0, std: 0.1, bounds: [0.5, 1.5], relative: true}
  pitch_controller.kd: {distribution: normal, mean: 1.0, std: 0.1, bounds: [0.5, 1.5], relative: true}
  roll_controller.kp: {distribution: normal, mean: 1.0, std: 0.1, bounds: [0.5, 1.5], relative: true}
  roll_controller.kd: {distribution: normal, mean: 1.0, std: 0.1, bounds: [0.5, 1.5], relative: true}
  # Motors from 80 % to 100 % of the rated 20 N*m.
  torque_limit: {distribution: uniform, low: 0.8, high: 1.0, relative: true}
