description: >-
  'staged-long-averaged' with a 3 M second stage (5 M in all, the issue's lower budget), averaged
  over its second half (1.5-3 M: 30 checkpoints): on set 3 the 2 M stage averaged beat the 1 M one
  by 2 points and its own end point by 4, so does a still longer stage keep paying
ppo:
  entropy_coef: 0.0
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 3000000
average_from: 0.5
start_from: paper
