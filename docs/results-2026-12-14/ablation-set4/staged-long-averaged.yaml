description: >-
  'staged-long' (a 2 M second stage) whose final policy is the mean of the weights saved over its
  second half (every 25 updates, 21 checkpoints): 'staged-long''s end points fell to 85.0 while its
  best checkpoints reached the 90s, so does the longer stage pay once its wandering is averaged out
ppo:
  entropy_coef: 0.0
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 2000000
average_from: 0.5
start_from: paper
