description: >-
  'staged' with a success bonus: the reward of the step that reaches the goal gains 2 (about 40 % of
  the 5 m progress an episode can earn), since progress alone pays a near miss of the 0.2 m circle
  almost as well as a hit
ppo:
  entropy_coef: 0.0
env:
  success_bonus: 2.0
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 1000000
start_from: paper
