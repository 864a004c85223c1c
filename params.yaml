# gptd3 pipeline parameters: the single source of every number (DESIGN section 2).
# Each dvc.yaml stage lists the sections it reads. Units are in the key names.

robot:                       # public Khepera I geometry (Webots Khepera1 model)
  wheel_radius_m: 0.0075
  axle_length_m: 0.052
  wheel_limit_rad_s: 50.0    # paper 5.1 raises the limit from 10 to 50

plant:                       # the hidden "true" plant; only gptd3.plant reads the actuator maps
  speed_noise_frac: 0.03     # 3 % Gaussian noise on measured v, omega (paper 5.2) and slip on the plant
  pose_noise_xy_m: 0.003     # pose-measurement noise seen by controllers on the plant backend
  pose_noise_theta_rad: 0.01
  robots:                    # per wheel (left, right): gain k, dead zone d (rad/s), sag b
    leader:     {gain: [0.97, 0.99], dead_zone_rad_s: [0.6, 0.8], sag: [0.02, 0.03]}
    follower_1: {gain: [0.92, 0.98], dead_zone_rad_s: [1.2, 0.9], sag: [0.05, 0.02]}
    follower_2: {gain: [0.88, 0.95], dead_zone_rad_s: [0.5, 1.6], sag: [0.08, 0.04]}
    follower_3: {gain: [0.99, 0.86], dead_zone_rad_s: [1.8, 1.0], sag: [0.01, 0.09]}
    follower_4: {gain: [0.90, 0.93], dead_zone_rad_s: [2.0, 1.9], sag: [0.10, 0.06]}

data:                        # stage 01 synthesize
  seed: 20250514
  n_samples: 200             # per robot (paper 5.2)
  command_limit_rad_s: 50.0  # commands uniform in [-50, 50]^2
  hold_s: 0.2                # one control period per sample
  test_grid_n: 40            # 40 x 40 = 1600 noise-free held-out inputs per robot

gp:                          # stage 02 fit_gp
  seed: 0
  iterations: 200
  learning_rate: 0.05
  ard: true
  noise_floor: 1.0e-6

scenario:
  dt_s: 0.01                 # physics step (paper 5.3)
  control_every: 20          # 5 Hz control
  episode_steps: 3000        # 30 s
  settle_tol_m: 0.05
  path: circle
  paths:
    circle:       {kind: circle, center_m: [0.8, 0.8], radius_m: 0.8, period_s: 30.0, heading_rad: 0.0, speed_m_s: 0.0}
    line:         {kind: line, center_m: [0.8, 0.0], radius_m: 0.0, period_s: 30.0, heading_rad: 0.785398, speed_m_s: 0.168}
    figure_eight: {kind: figure_eight, center_m: [0.8, 0.8], radius_m: 0.8, period_s: 30.0, heading_rad: 0.0, speed_m_s: 0.0}
  starts:                    # stage-1 test starts (x, y, theta)
    origin: [0.0, 0.0, 0.0]
    untrained: [2.2, 0.1, 0.0]

profiles:
  smoke:                     # CI: the same code path with small budgets
    gp:
      iterations: 80
