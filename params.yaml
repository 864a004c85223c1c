# gptd3 pipeline parameters: the single source of every number (the scenario is explained in docs/method.md).
# Each dvc.yaml stage lists the sections it reads. Units are in the key names.

robot:                       # the Webots Khepera1 model's values
  wheel_radius_m: 0.0075
  axle_length_m: 0.052
  wheel_limit_rad_s: 50.0    # from 10 (paper 5.1)
  body_radius_m: 0.0275      # 55 mm across

plant:
  backend: mujoco
  speed_noise_frac: 0.03     # paper 5.2
  pose_noise_xy_m: 0.003
  pose_noise_theta_rad: 0.01
  physics:                   # why these values: docs/method.md
    timestep_s: 0.002        # implicitfast integrator, Newton solver, pyramidal friction cone
    body_height_m: 0.03
    body_mass_kg: 0.058      # + 2 wheels of 5 g + 2 casters of 1 g = 70 g (the webots chassis: 60 g body, no casters)
    wheel_mass_kg: 0.005
    wheel_width_m: 0.001     # an O-ring tyre
    motor_kv_nm_s: 1.0e-3    # torque = kv * (strength * command - wheel speed); stiff, like Webots' motors
    back_emf_nm_s: 2.0e-5    # no-load gain kv / (kv + damping) = 0.98
    armature_kg_m2: 1.0e-6
    tyre_friction: [1.0, 0.0, 0.0]
  motors: webots
  chassis: webots            # Webots' Khepera1.proto: the body hangs below its axle, no casters (docs/method.md)
  robots:                    # friction 1e-3 N m = a dead zone of 1 rad/s; traction needs ~3.7e-3 N m
    leader:     {motor_strength: [0.98, 1.00], torque_limit_nm: [5.0e-3, 5.0e-3], wheel_friction_nm: [0.6e-3, 0.8e-3], tyre_radius_scale: [1.00, 1.00], payload_kg: 0.0}
    follower_1: {motor_strength: [0.93, 0.99], torque_limit_nm: [5.0e-3, 4.5e-3], wheel_friction_nm: [1.2e-3, 0.9e-3], tyre_radius_scale: [0.99, 1.00], payload_kg: 0.005}
    follower_2: {motor_strength: [0.89, 0.96], torque_limit_nm: [4.5e-3, 5.0e-3], wheel_friction_nm: [0.5e-3, 1.6e-3], tyre_radius_scale: [1.00, 0.97], payload_kg: 0.010}
    follower_3: {motor_strength: [1.00, 0.87], torque_limit_nm: [5.5e-3, 4.0e-3], wheel_friction_nm: [1.8e-3, 1.0e-3], tyre_radius_scale: [0.98, 0.99], payload_kg: 0.0}
    follower_4: {motor_strength: [0.90, 0.92], torque_limit_nm: [4.0e-3, 4.0e-3], wheel_friction_nm: [2.0e-3, 1.9e-3], tyre_radius_scale: [0.96, 0.97], payload_kg: 0.020}   # a worn robot

data:
  seed: 20250514
  n_samples: 200
  command_limit_rad_s: 50.0
  hold_s: 0.2                # one control period per sample; measured: the mean over its second half
  test_grid_n: 40

gp:
  seed: 0
  iterations: 200
  learning_rate: 0.05
  ard: true
  noise_floor: 1.0e-6
  figure_robot: follower_1
  inputs: command            # stage 07 compares the two

scenario:
  dt_s: 0.01                 # paper 5.3
  control_every: 20
  episode_steps: 3000
  settle_tol_m: 0.05
  settle_dwell_s: 5.0
  path: circle
  paths:
    circle:       {kind: circle, center_m: [0.8, 0.8], radius_m: 0.8, period_s: 30.0, heading_rad: 0.0, speed_m_s: 0.0}
    line:         {kind: line, center_m: [0.8, 0.0], radius_m: 0.0, period_s: 30.0, heading_rad: 0.785398, speed_m_s: 0.168}
    figure_eight: {kind: figure_eight, center_m: [0.8, 0.8], radius_m: 0.8, period_s: 30.0, heading_rad: 0.0, speed_m_s: 0.0}
  starts:
    origin: [0.0, 0.0, 0.0]
    untrained: [2.2, 0.1, 0.0]

stage1:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]   # two seed sets of 10 (0-9, 10-19): every verdict is judged on each
  total_steps: 40000         # = 267 episodes
  checkpoint_every: 6000
  workers: auto
  train_robots: [follower_1, follower_2, follower_3, follower_4]
  eval_robot: follower_1
  eval_plant_episodes: 3
  validation_episodes: 8
  action_range: 40.0         # paper 4.3
  observation: {error_scale_m: 0.5, sum_scale_m: 10.0, delta_scale_m: 0.05, clip: 10.0}
  train_starts:
    x_range_m: [-0.6, 2.6]
    y_range_m: [-0.6, 2.2]
    exclude_radius_m: 0.3
  reward:                    # the constants of paper 5.3
    variant: dense
    p_threshold_m: 0.35
    k_d: 5.0
    r1: 0.2
    u_min_rad_s: 10.0
    action_penalty: -2.0
    k_p: 5.0
    k_dx: 20.0
    k_dy: 20.0
    k_e: 2.0                 # ours
  td3: &td3                  # stage2.td3 takes them all (the YAML merge key <<) but the buffer
    learning_rate: 0.001
    buffer_size: 100000
    batch_size: 128
    gamma: 0.99
    tau: 0.005
    learning_starts: 1500
    action_noise_std: 0.1
    policy_delay: 2
    target_noise: 0.2
    target_noise_clip: 0.5
    actor_hidden: [64, 64]
    critic_hidden: [64, 64]
    train_freq: 1
    gradient_steps: 1
  train_dynamics: select
  variant_seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  validation:
    seed: 20000
    scenarios: 48            # 6 per path kind and start distance
    near_m: [0.05, 0.3]
    far_m: [0.8, 1.5]
    sine_amplitude_m: [0.1, 0.25]
    sine_period_s: [12.0, 24.0]
    bootstrap: 2000
  randomisation:             # the report states these ranges
    wheel_gain: [0.65, 1.05]
    delay_steps: [0, 4]              # 0 to 40 ms of command delay
    line_fraction: 0.3
    circle_center_m: [[0.5, 1.1], [0.5, 1.1]]
    circle_radius_m: [0.5, 1.0]
    circle_speed_m_s: [0.08, 0.17]   # at most the test circle's 0.168 m/s (the 0.65 gain caps a robot near 0.17)
    clockwise_fraction: 0.5
    line_start_m: [[-0.2, 1.8], [-0.2, 1.8]]
    line_speed_m_s: [0.06, 0.17]
  residual_bound: 0.25

baselines:
  pid: {kp: [20.0, 8.0], ki: [2.0, 5.0], kd: [0.1, 0.05]}
  kanayama: {k_x: 4.0, k_y: 100.0, k_theta: 20.0}           # ours, at Khepera scale (see gptd3/agents/trackers.py)
  mppi: {horizon_steps: 10, samples: 256, temperature: 3.0, position_scale_m: 0.01, noise_std_rad_s: 5.0, variance_weight: 0.0, seed: 0}   # picked on 8 training-distribution starts

formation:                   # the V slots are ours
  slots_m:
    follower_1: [-0.15, 0.10]
    follower_2: [-0.15, -0.10]
    follower_3: [-0.30, 0.20]
    follower_4: [-0.30, -0.20]
  starts:
    follower_1: [0.0, 0.0, 0.0]
    follower_2: [-0.5, -0.2, 0.0]
    follower_3: [0.1, 0.3, 0.0]
    follower_4: [0.25, -0.25, 1.0]
  neighbour_scale_m: 0.5

stage2:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]
  baseline_seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  total_steps: 30000         # = 200 episodes
  checkpoint_every: 3000
  workers: auto
  action_range: 2.5
  k_d2: 50.0
  k_c: 1.0
  train_start_jitter_m: 0.1
  train_start_jitter_rad: 0.3
  eval_plant_episodes: 2
  consensus_gain: 0.5
  td3:
    <<: *td3                 # stage1.td3's settings, with:
    buffer_size: 120000

evaluate:
  workers: auto
  paths: [circle, line, figure_eight]
  grid:                      # 5 x 5 positions x 2 headings = 50 starts
    x_m: [-0.4, 2.0]
    y_m: [-0.4, 2.0]
    n: 5
    headings_rad: [0.0, 3.14159]
    plant_paths: [figure_eight]   # why: on its GP model the robot cannot keep up with this path (REPORT.md)
    plant_noise_runs: 1
  robustness:
    noise_fracs: [0.0, 0.03, 0.06, 0.1]
    changes:
      motor_one_0.7: &weak_motor {motor_strength: [0.7, 1.0]}   # the anchors (&) are adapt.changes' too
      motor_both_0.7: {motor_strength: [0.7, 0.7]}
      tyre_-5%: &worn_tyres {tyre_radius: [0.95, 0.95]}
      payload_+50%: &payload {payload_frac: 0.5}
      floor_friction_0.5: {floor_friction: 0.5}
      swapped_builds: {mismatch: true}
      torque_limited: &slow_motors {motors: torque_limited}
    mismatch: {follower_1: follower_4, follower_2: follower_3, follower_3: follower_2, follower_4: follower_1}
    hardest: {motor_strength: [0.7, 0.7], tyre_radius: [0.95, 0.95], payload_frac: 0.5, floor_friction: 0.5, speed_noise_frac: 0.1, mismatch: true}
  ablations:
    nominal_seeds: [0, 1]
    literal_seeds: [0, 1]
    no_action_seeds: [0, 1]  # stage 04 then trains 14 jobs, 7 rounds on 2 cores (15 left one core idle a round)

adapt:
  workers: auto
  changes:                   # four of evaluate.robustness.changes (its anchors) and the first three at once
    motor_one_0.7: *weak_motor
    tyre_-5%: *worn_tyres
    payload_+50%: *payload
    combined: {<<: [*weak_motor, *worn_tyres, *payload]}
    torque_limited: *slow_motors
  new_samples: [0, 25, 50, 100, 200]
  finetune_steps: [0, 2000, 5000]
  finetune_at:
    motor_one_0.7: [25, 100, 200]   # each cell costs about 70 s on 2 cores
  eval_episodes: 1
  refit_iterations: 60
  keep_old: 100
  test_grid_n: 12
  seed: 606
  paths: [figure_eight]

state_gp:
  workers: auto
  motors: [webots, torque_limited]
  td3_motors: [torque_limited]
  td3_seeds: [0, 1, 2]
  td3_dynamics: posterior
  bootstrap: 2000

rl:
  backend: batched           # a recipe's seeds train in lockstep, their networks stacked (gptd3/rl/batched.py)
  batch_seeds: 10
  device: cpu                # the committed run and its bit-identity; cuda moves the batched learner's networks to a GPU

runner: local

profiles:
  smoke:                     # CI: the same code path with small budgets
    data:
      test_grid_n: 16
    gp:
      iterations: 40
    baselines:
      mppi: {samples: 64, horizon_steps: 5}
    stage1:
      seeds: [0, 1]
      total_steps: 600
      checkpoint_every: 300
      eval_plant_episodes: 1
      validation_episodes: 2
      variant_seeds: [0]
      validation: {scenarios: 8}
      td3: &smoke_td3 {learning_starts: 150, buffer_size: 2000}
    stage2:
      seeds: [0, 1]
      baseline_seeds: [0]
      total_steps: 300
      checkpoint_every: 150
      eval_plant_episodes: 1
      td3: *smoke_td3
    evaluate:
      paths: [figure_eight]
      grid: {n: 2, headings_rad: [0.0]}
      robustness:
        noise_fracs: [0.1]
        changes: {motor_both_0.7: ~, tyre_-5%: ~, payload_+50%: ~, floor_friction_0.5: ~, swapped_builds: ~}   # ~ drops an entry
      ablations: {nominal_seeds: [0], literal_seeds: [0], no_action_seeds: [0]}
    adapt:
      changes: {tyre_-5%: ~, payload_+50%: ~, combined: ~}
      new_samples: [0, 25]
      finetune_steps: [0, 200]
      finetune_at: {motor_one_0.7: [25]}
      refit_iterations: 20
      test_grid_n: 4
    state_gp:
      motors: [torque_limited]
      td3_seeds: [0]
