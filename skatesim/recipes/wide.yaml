description: >-
  the paper's recipe with 2 x 256 networks (actor and critic); the first stage of 'reliable'
ppo:
  hidden_dims: [256, 256]
