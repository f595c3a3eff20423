description: >-
  networks of 2 x 256 (actor and critic)
ppo:
  hidden_dims: [256, 256]
