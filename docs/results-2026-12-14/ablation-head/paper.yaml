description: >-
  the paper's recipe (Baselines PPO2 defaults, 2 x 64 tanh, observation normaliser)
