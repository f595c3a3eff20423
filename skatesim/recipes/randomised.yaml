description: >-
  per episode: total mass scale and servo kp scale in [0.8, 1.2], friction mu in [0.4, 1.2] (the
  paper's [0.5, 1] widened), for robustness across engines
env:
  friction_range: [0.4, 1.2]
  gain_scale_range: [0.8, 1.2]
  mass_scale_range: [0.8, 1.2]
