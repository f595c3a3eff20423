description: >-
  'wide-staged-long-averaged' continuing the best of three 'wide' first stages (seeds s, s + 1000
  and s + 2000) on the 100 validation terrains: with two candidates the second stage still kept the
  order of its starts (90 held-out from a first stage of 81 on validation, against 97 from 97), and
  two 'wide' first stages in six scored under 60, so does a third candidate lift the weakest seed
  (fixed while the s + 2000 runs were training, before any was evaluated)
ppo:
  entropy_coef: 0.0
  hidden_dims: [256, 256]
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 2000000
average_from: 0.5
start_from: wide
first_stage_candidates: 3
