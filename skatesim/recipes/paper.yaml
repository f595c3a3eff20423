description: >-
  the paper's recipe: Baselines PPO2 defaults, 2 x 64 tanh networks (actor and critic), the
  observation normaliser; the budget is the command's --steps (the paper's skate-to-goal: 2 M env
  steps)
