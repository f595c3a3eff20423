description: >-
  perceptive (the paper's policy is blind): also observes the terrain height under each skate and
  0.1 m around it (20 heights from the height field)
env:
  height_scan_radius: 0.1
