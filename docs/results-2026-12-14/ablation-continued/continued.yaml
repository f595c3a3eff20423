description: >-
  the control for 'staged': the paper's recipe, then 1 M more steps of it, unchanged, from its final
  policy (as many steps as 'staged', nothing else changed)
total_steps: 1000000
start_from: paper
