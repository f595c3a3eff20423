description: >-
  'reliable' choosing among three 'wide' first stages per seed (seeds s, s + 1000, s + 2000) instead
  of four: the recipe of the shipped goal_fs-cs_mujoco_wide-staged-long-averaged-best-of-3; 8 M env
  steps per seed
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
