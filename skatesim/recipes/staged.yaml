description: >-
  a second stage: a 'paper' run's final policy trained 1 M more env steps on the held-out amplitude
  range [0, 0.2] m per episode without the entropy bonus (PPO2's default entropy coefficient 0), so
  the sampled policy sharpens toward the deterministic one
ppo:
  entropy_coef: 0.0
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 1000000
start_from: paper
