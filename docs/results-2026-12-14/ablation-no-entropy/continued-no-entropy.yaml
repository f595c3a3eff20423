description: >-
  the paper's recipe, then 1 M more steps without the entropy bonus, on the paper's 0.1 m amplitude:
  the entropy removal alone, the fourth corner beside 'continued' (neither change), 'staged-entropy'
  (the range alone) and 'staged' (both)
ppo:
  entropy_coef: 0.0
total_steps: 1000000
start_from: paper
