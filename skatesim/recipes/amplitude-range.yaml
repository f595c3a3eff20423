description: >-
  trained on the held-out amplitude range [0, 0.2] m per episode instead of 0.1 m
env:
  terrain_amplitude: 0.2
  terrain_amplitude_range: [0.0, 0.2]
