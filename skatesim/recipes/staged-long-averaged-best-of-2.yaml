description: >-
  'staged-long-averaged' continuing the better of two 'paper' first stages per seed (seeds s and s +
  1000), the one with more successes on 100 validation terrains (seed 20000, never the held-out
  ones); 6 M env steps per seed
ppo:
  entropy_coef: 0.0
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 2000000
average_from: 0.5
start_from: paper
first_stage_candidates: 2
