description: >-
  'staged' with a 2 M second stage whose final policy is the mean of the weights saved over its
  second half (every 25 updates, 21 checkpoints): the best recipe measured at the paper's 2 x 64
  size when its first stage is a good one
ppo:
  entropy_coef: 0.0
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 2000000
average_from: 0.5
start_from: paper
