description: >-
  'wide-staged-long-averaged''s second stage on the paper's 0.1 m amplitude: the entropy removal
  alone, the fourth corner of the second stage's 2 x 2
ppo:
  entropy_coef: 0.0
  hidden_dims: [256, 256]
total_steps: 2000000
average_from: 0.5
start_from: wide
