description: >-
  'staged' keeping the paper's entropy bonus (entropy_coef 0.01): the held-out amplitude range
  alone; beside 'continued' and 'staged' it separates the range from the entropy removal
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 1000000
start_from: paper
