description: >-
  'staged-long-averaged' averaged over its last quarter instead (1.5-2 M: 11 checkpoints), the
  window the validation terrains (seed 20000) chose on set 3's runs (95.3 against the half's 93.3);
  fixed before any run of it was trained, to judge that choice on first stages it was not made on
ppo:
  entropy_coef: 0.0
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 2000000
average_from: 0.75
start_from: paper
