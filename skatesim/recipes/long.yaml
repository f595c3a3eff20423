description: >-
  10 M env steps (5x the paper's skate-to-goal budget)
total_steps: 10000000
