description: >-
  the paper's recipe (2 M steps), then 1 M more from its final policy on the held-out amplitude
  range [0, 0.2] m per episode, without the entropy bonus (ppo2's default ent_coef 0), which lets
  the sampled policy sharpen toward the deterministic one
ppo:
  entropy_coef: 0.0
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
total_steps: 1000000
start_from: paper
