description: >-
  the paper's recipe without the observation normaliser (what the normaliser buys)
ppo:
  obs_normalization: false
