description: >-
  2 x 256 networks and 10 M env steps
ppo:
  hidden_dims: [256, 256]
total_steps: 10000000
