description: >-
  'staged' whose second stage collects 8192 env steps per update instead of 2048 (4 mini-batches of
  2048, not 512): its checkpoints moved by up to 16 points from one to the next even under an
  annealed rate, so does a less noisy gradient, from fewer updates, settle at a better point
ppo:
  entropy_coef: 0.0
  steps_per_update: 8192
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 1000000
start_from: paper
