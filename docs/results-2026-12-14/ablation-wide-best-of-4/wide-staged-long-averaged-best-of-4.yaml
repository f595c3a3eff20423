description: >-
  'wide-staged-long-averaged' continuing the best of four 'wide' first stages (seeds s to s + 3000)
  on the 100 validation terrains: with three the weakest seed's start was still one of 92 on
  validation (94 held-out after its second stage, 91 in PyBullet), and two 'wide' first stages in
  nine scored over 92, so does a fourth candidate lift it (fixed while the s + 3000 runs were
  training, before any was evaluated)
ppo:
  entropy_coef: 0.0
  hidden_dims: [256, 256]
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 2000000
average_from: 0.5
start_from: wide
first_stage_candidates: 4
