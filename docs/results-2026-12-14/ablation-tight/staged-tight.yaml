description: >-
  'staged' whose second stage ends an episode only within 0.1 m of the goal (half the 0.2 m circle
  it is judged on): its failures are lateral misses of 0.2-0.4 m that skate on past; does a tighter
  circle aim the policy at the goal's centre, and teach it to come back by keeping the episodes that
  pass it going
ppo:
  entropy_coef: 0.0
env:
  success_radius: 0.1
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 1000000
start_from: paper
