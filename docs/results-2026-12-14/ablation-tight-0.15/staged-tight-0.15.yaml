description: >-
  'staged-tight' with a training circle of 0.15 m, between 'staged' (0.2 m: its failures skate on
  past the goal) and 'staged-tight' (0.1 m: most of its failures stall short of it)
ppo:
  entropy_coef: 0.0
env:
  success_radius: 0.15
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 1000000
start_from: paper
