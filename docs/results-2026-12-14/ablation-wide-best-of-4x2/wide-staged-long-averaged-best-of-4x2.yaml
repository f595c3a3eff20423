description: >-
  'wide-staged-long-averaged-best-of-4' with two second stages per seed from the chosen first stage
  (training seeds s and s + 1000), keeping the one whose fewest validation successes in any engine
  of the ablation is the most (a tie keeps seed s): best-of-4's weak seed met the bar in MuJoCo (97)
  and missed it in PyBullet (94) from a first stage no candidate beat, so does choosing the second
  stage on every engine lift it (fixed while the new second stages were training, before any was
  evaluated)
ppo:
  entropy_coef: 0.0
  hidden_dims: [256, 256]
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 2000000
average_from: 0.5
start_from: wide
first_stage_candidates: 4
second_stage_candidates: 2
