description: >-
  'wide-staged-long-averaged''s second stage keeping the entropy bonus (0.01): the held-out
  amplitude range alone, beside 'wide-continued-long-averaged' (neither change) and
  'wide-continued-no-entropy-long-averaged' (the entropy removal alone)
ppo:
  hidden_dims: [256, 256]
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 2000000
average_from: 0.5
start_from: wide
