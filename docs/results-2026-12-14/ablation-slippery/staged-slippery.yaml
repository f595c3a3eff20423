description: >-
  'staged' whose second stage draws each episode's friction from [0.3, 1.0] instead of the held-out
  [0.5, 1.0]: half the terrains that fail repeatedly have mu < 0.61, so the policy trains where grip
  is scarcer than it is ever judged on (0.3 chosen, not tuned)
ppo:
  entropy_coef: 0.0
env:
  friction_range: [0.3, 1.0]
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 1000000
start_from: paper
