description: >-
  'staged-long-averaged' with 2 x 256 networks in both stages: its 2 M second stage (held-out
  amplitude range, no entropy bonus, the mean of the weights saved over its second half) continues a
  'wide' first stage instead of a 'paper' one: does the wider network, the issue's variant, make the
  better start (fixed while the 'wide' runs were training, before any was evaluated)
ppo:
  entropy_coef: 0.0
  hidden_dims: [256, 256]
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 2000000
average_from: 0.5
start_from: wide
