description: >-
  'wide-staged-long-averaged-best-of-4' whose second stage also draws each episode's mass and servo
  gain scales from [0.8, 1.2] and friction from [0.4, 1.2] ('randomised''s ranges): best-of-4's weak
  seed misses the bar in PyBullet only (94.2 % on 400 fresh terrains, 97.0 % in MuJoCo), by near
  misses that skate past the goal, so does a second stage trained on varied dynamics finish its
  approach in engines it never trained in (fixed before any run of it was trained)
ppo:
  entropy_coef: 0.0
  hidden_dims: [256, 256]
env:
  friction_range: [0.4, 1.2]
  gain_scale_range: [0.8, 1.2]
  mass_scale_range: [0.8, 1.2]
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 2000000
average_from: 0.5
start_from: wide
first_stage_candidates: 4
