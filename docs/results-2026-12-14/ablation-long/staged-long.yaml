description: >-
  'staged' with a second stage twice as long: 2 M more steps from the paper's final policy (4 M in
  all) on the held-out amplitude range, without the entropy bonus; what a longer second stage buys
ppo:
  entropy_coef: 0.0
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 2000000
start_from: paper
