description: >-
  amplitude curriculum: per-episode amplitude from [0, a], a opening linearly from 0 to 0.2 m over
  the first 1 M env steps (half the paper's budget)
env:
  amplitude_curriculum_steps: 1000000
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
