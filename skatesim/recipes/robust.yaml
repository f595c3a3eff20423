description: >-
  the best-blind-variant candidate: curriculum (over 5 M steps) + randomised + 2 x 256 networks + 10
  M env steps
ppo:
  hidden_dims: [256, 256]
env:
  amplitude_curriculum_steps: 5000000
  friction_range: [0.4, 1.2]
  gain_scale_range: [0.8, 1.2]
  mass_scale_range: [0.8, 1.2]
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 10000000
