description: >-
  the control for 'wide-staged-long-averaged''s second stage: 2 M more steps of the 'wide' recipe,
  unchanged (0.1 m amplitude, entropy bonus 0.01), averaged over the second half: does any more
  training lose a strong first stage's successes, or do the stage's changes
ppo:
  hidden_dims: [256, 256]
total_steps: 2000000
average_from: 0.5
start_from: wide
