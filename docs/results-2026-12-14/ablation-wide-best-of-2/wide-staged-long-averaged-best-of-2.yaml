description: >-
  'wide-staged-long-averaged' continuing the better of two 'wide' first stages (seeds s and s +
  1000) on the 100 validation terrains (seed 20000, never the held-out ones): one 'wide' first stage
  in three ended weak (63 held-out, against 92 and 96) and its second stage stayed the weakest (86),
  as 'paper''s did before 'staged-long-averaged-best-of-2'
ppo:
  entropy_coef: 0.0
  hidden_dims: [256, 256]
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 2000000
average_from: 0.5
start_from: wide
first_stage_candidates: 2
