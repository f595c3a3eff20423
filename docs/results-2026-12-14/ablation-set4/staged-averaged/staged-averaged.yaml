description: >-
  'staged' whose final policy is the mean of the weights its second stage saved over its second half
  (every 25 updates, 11 checkpoints; train/ppo/averaging.py): its held-out count moves by up to 16
  points from one checkpoint to the next, so take the centre of where the updates wander, not where
  the last one stopped
ppo:
  entropy_coef: 0.0
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 1000000
average_from: 0.5
start_from: paper
