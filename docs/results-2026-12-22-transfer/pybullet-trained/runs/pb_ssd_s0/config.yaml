env:
  task: skate-straight
  system: ss-derived
  backend: pybullet
  num_envs: 64
  ik_mode: table
  reference_slew: joint
  episode_length: 1000
  dt: 0.002
  decimation: 10
  eps_y: 0.01
  eps_phi: 0.01
  eps_joint: 0.01
  box_y: 0.1
  box_phi: 0.3
  friction_range:
  - 1.0
  - 1.0
  terrain_amplitude: 0.0
  terrain_amplitude_range: null
  terrain_period: 6.283185307179586
  terrain_seed: 0
  shift_range:
  - -1.0
  - 1.0
  init_joint_noise: 0.01
  init_velocity_noise: 0.05
  mass_scale: 1.0
  gain_scale: 1.0
  mass_scale_range: null
  gain_scale_range: null
  amplitude_curriculum_steps: 0
  height_scan_radius: 0.0
  goal:
  - 5.0
  - 0.0
  success_radius: 0.2
  success_bonus: 0.0
  max_base_speed: 50.0
  max_joint_speed: 500.0
  seed: 0
  num_threads: null
  num_workers: 1
  device: null
  warp:
    nconmax: 64
    njmax: 256
ppo:
  steps_per_update: 2048
  num_learning_epochs: 4
  num_mini_batches: 4
  clip_param: 0.2
  gamma: 0.99
  lam: 0.95
  learning_rate: 0.0003
  schedule: fixed
  value_loss_coef: 0.5
  max_grad_norm: 0.5
  entropy_coef: 0.01
  hidden_dims:
  - 64
  - 64
  activation: tanh
  obs_normalization: true
total_steps: 1001472
save_interval: 10
seed: 0
init_from: null
average_from: null
torch_threads: 1
