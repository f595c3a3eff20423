description: >-
  'staged' with its second stage's learning rate annealed linearly from 3e-4 to 0 (what Baselines'
  MuJoCo defaults do): does the second stage settle, where the fixed rate kept it moving by up to 16
  points between checkpoints
ppo:
  entropy_coef: 0.0
  schedule: linear
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 1000000
start_from: paper
