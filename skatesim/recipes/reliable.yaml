description: >-
  the most reliable skate-to-goal recipe measured: a 2 M second stage on 2 x 256 networks (the
  held-out amplitude range [0, 0.2] m, no entropy bonus, the final policy the mean of the weights
  saved over its second half) continuing the best of four 'wide' first stages per seed (seeds s to s
  + 3000) on 100 validation terrains (seed 20000, never the held-out ones); 10 M env steps per seed
aliases: [wide-staged-long-averaged-best-of-4]  # older names of this recipe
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
