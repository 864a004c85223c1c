# gptd3 pipeline parameters: the single source of every number (the scenario is explained in docs/method.md).
# Each dvc.yaml stage lists the sections it reads. Units are in the key names.

robot:                       # public Khepera I geometry (Webots Khepera1 model)
  wheel_radius_m: 0.0075
  axle_length_m: 0.052
  wheel_limit_rad_s: 50.0    # paper 5.1 raises the limit from 10 to 50
  body_radius_m: 0.0275      # round body 55 mm across

plant:                       # the hidden "true" plant; only gptd3.robot.plant reads the robot builds
  backend: mujoco            # mujoco (physics, the default) or kinematic (the same robots' steady-state map)
  speed_noise_frac: 0.03     # 3 % Gaussian noise on measured v, omega (paper 5.2); also on wheel set-points
  pose_noise_xy_m: 0.003     # pose-measurement noise seen by controllers on the plant backends
  pose_noise_theta_rad: 0.01
  physics:                   # MuJoCo settings shared by every robot (why these values: docs/method.md)
    timestep_s: 0.002        # implicitfast integrator, Newton solver, pyramidal friction cone
    body_height_m: 0.03
    body_mass_kg: 0.058      # + 2 wheels of 5 g + 2 casters of 1 g = 70 g
    wheel_mass_kg: 0.005
    wheel_width_m: 0.001     # O-ring tyre contact width
    motor_kv_nm_s: 1.0e-3    # velocity-servo gain: torque = kv * (strength * command - wheel speed); stiff, like Webots' motors
    back_emf_nm_s: 2.0e-5    # wheel-joint damping (no-load gain kv / (kv + damping) = 0.98)
    armature_kg_m2: 1.0e-6   # rotor inertia through the gearbox
    tyre_friction: [1.0, 0.0, 0.0]   # slide, torsional, rolling
  motors: webots             # webots: the paper's Khepera motors (stiff servo, torque above what traction needs) | torque_limited: the slow motors of earlier runs (docs/method.md)
  robots:                    # per wheel (left, right); friction / kv is the dead zone (1e-3 N m = 1 rad/s); traction needs ~3.7e-3 N m
    leader:     {motor_strength: [0.98, 1.00], torque_limit_nm: [5.0e-3, 5.0e-3], wheel_friction_nm: [0.6e-3, 0.8e-3], tyre_radius_scale: [1.00, 1.00], payload_kg: 0.0}
    follower_1: {motor_strength: [0.93, 0.99], torque_limit_nm: [5.0e-3, 4.5e-3], wheel_friction_nm: [1.2e-3, 0.9e-3], tyre_radius_scale: [0.99, 1.00], payload_kg: 0.005}
    follower_2: {motor_strength: [0.89, 0.96], torque_limit_nm: [4.5e-3, 5.0e-3], wheel_friction_nm: [0.5e-3, 1.6e-3], tyre_radius_scale: [1.00, 0.97], payload_kg: 0.010}
    follower_3: {motor_strength: [1.00, 0.87], torque_limit_nm: [5.5e-3, 4.0e-3], wheel_friction_nm: [1.8e-3, 1.0e-3], tyre_radius_scale: [0.98, 0.99], payload_kg: 0.0}
    follower_4: {motor_strength: [0.90, 0.92], torque_limit_nm: [4.0e-3, 4.0e-3], wheel_friction_nm: [2.0e-3, 1.9e-3], tyre_radius_scale: [0.96, 0.97], payload_kg: 0.020}   # a worn robot

data:                        # stage 01 synthesize
  seed: 20250514
  n_samples: 200             # per robot (paper 5.2)
  command_limit_rad_s: 50.0  # commands uniform in [-50, 50]^2
  hold_s: 0.2                # one control period per sample; measured: the mean over its second half
  test_grid_n: 40            # 40 x 40 = 1600 noise-free held-out inputs per robot, driven the same way

gp:                          # stage 02 fit_gp
  seed: 0
  iterations: 200
  learning_rate: 0.05
  ard: true
  noise_floor: 1.0e-6
  figure_robot: follower_1   # whose GP surface the Fig. 6 analogue draws
  inputs: command            # command: (u_l, u_r) -> (v, omega), the paper's | command_and_twist: also the twist of the hold before (stage 07 compares them)

scenario:
  dt_s: 0.01                 # physics step (paper 5.3)
  control_every: 20          # 5 Hz control
  episode_steps: 3000        # 30 s
  settle_tol_m: 0.05         # settled: inside this from the settling step to the episode end ...
  settle_dwell_s: 5.0        # ... for at least this long
  path: circle
  paths:
    circle:       {kind: circle, center_m: [0.8, 0.8], radius_m: 0.8, period_s: 30.0, heading_rad: 0.0, speed_m_s: 0.0}
    line:         {kind: line, center_m: [0.8, 0.0], radius_m: 0.0, period_s: 30.0, heading_rad: 0.785398, speed_m_s: 0.168}
    figure_eight: {kind: figure_eight, center_m: [0.8, 0.8], radius_m: 0.8, period_s: 30.0, heading_rad: 0.0, speed_m_s: 0.0}
  starts:                    # stage-1 test starts (x, y, theta)
    origin: [0.0, 0.0, 0.0]
    untrained: [2.2, 0.1, 0.0]

stage1:                      # stage 03 train_stage1: TD3_1 in the GP virtual environment
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]   # 10 seeds, so that a finding about TD3_1 rests on more than the spread of a few
  total_steps: 40000         # learning steps (5 Hz control steps) per seed = 267 episodes
  checkpoint_every: 6000
  workers: auto
  train_robots: [follower_1, follower_2, follower_3, follower_4]   # one GP sampled per episode
  eval_robot: follower_1
  eval_plant_episodes: 3
  validation_episodes: 8     # model selection on training-distribution starts (never the test starts)
  action_range: 40.0         # paper 4.3: TD3_1 range 40
  observation: {error_scale_m: 0.5, sum_scale_m: 10.0, delta_scale_m: 0.05, clip: 10.0}
  train_starts:
    x_range_m: [-0.6, 2.6]
    y_range_m: [-0.6, 2.2]
    exclude_radius_m: 0.3    # the untrained test start (scenario.starts.untrained) and this neighbourhood stay out
  reward:                    # paper 5.3 constants; variant: see gptd3/envs/rewards.py
    variant: dense
    p_threshold_m: 0.35
    k_d: 5.0
    r1: 0.2
    u_min_rad_s: 10.0
    action_penalty: -2.0
    k_p: 5.0
    k_dx: 20.0
    k_dy: 20.0
    k_e: 2.0                 # ours: the added dense term (variant dense)
  td3: &td3                  # the TD3 settings; stage2.td3 takes them all (the YAML merge key <<) but the buffer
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
  train_dynamics: select     # mean (paper) | posterior | randomised | select: the best of the three on validation
  variant_seeds: [0, 1, 2]   # every variant and the residual TD3_1 train on these (the ablation table)
  validation:                # the blind validation set that picks the default TD3_1 and residual (docs/method.md)
    seed: 20000
    scenarios: 48            # 4 path kinds (circle left, circle right, line, sine) x near / far starts, 6 each
    near_m: [0.05, 0.3]      # a near start's distance from the path's first point
    far_m: [0.8, 1.5]
    sine_amplitude_m: [0.1, 0.25]
    sine_period_s: [12.0, 24.0]
    bootstrap: 2000          # resamples of each score's 95 % interval (seeds and scenarios)
  randomisation:             # the randomised variant, drawn per training episode (stated in the report)
    wheel_gain: [0.65, 1.05]         # per wheel
    delay_steps: [0, 4]              # 0 to 40 ms of command delay
    line_fraction: 0.3               # straight lines; the rest are circles
    circle_center_m: [[0.5, 1.1], [0.5, 1.1]]
    circle_radius_m: [0.5, 1.0]
    circle_speed_m_s: [0.08, 0.17]   # at most the test circle's 0.168 m/s (the 0.65 gain caps a robot near 0.17)
    clockwise_fraction: 0.5          # share of clockwise circles: both ways alike, as tracking is symmetric under reflection
    line_start_m: [[-0.2, 1.8], [-0.2, 1.8]]
    line_speed_m_s: [0.06, 0.17]
  residual_bound: 0.25       # td3_residual: Kanayama + at most 25 % of the action range per channel

baselines:
  pid: {kp: [20.0, 8.0], ki: [2.0, 5.0], kd: [0.1, 0.05]}   # paper 5.3 (x / y)
  kanayama: {k_x: 4.0, k_y: 100.0, k_theta: 20.0}           # ours, Khepera scale (see gptd3/agents/trackers.py)
  mppi: {horizon_steps: 10, samples: 256, temperature: 3.0, position_scale_m: 0.01, noise_std_rad_s: 5.0, variance_weight: 0.0, seed: 0}   # GP-MPPI (gptd3/control/mppi.py); picked on 8 training-distribution starts

formation:                   # paper 5.4 starts; V formation behind the leader (ours)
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

stage2:                      # stage 04 train_stage2
  seeds: [0, 1, 2, 3, 4, 5]  # TD3_2 seed s is trained on top of TD3_1 seed s
  baseline_seeds: [0, 1, 2]  # DDPG and TD3 from scratch
  total_steps: 30000         # formation steps per run (x 4 follower transitions) = 200 episodes
  checkpoint_every: 3000
  workers: auto
  action_range: 2.5          # paper 4.3
  k_d2: 50.0                 # paper 5.4
  k_c: 1.0
  train_start_jitter_m: 0.1
  train_start_jitter_rad: 0.3
  eval_plant_episodes: 2
  consensus_gain: 0.5
  td3:
    <<: *td3                 # stage1.td3's settings, with:
    buffer_size: 120000

evaluate:                    # stage 05
  workers: auto
  paths: [circle, line, figure_eight]
  grid:                      # 5 x 5 positions x 2 headings = 50 starts around the leader paths
    x_m: [-0.4, 2.0]
    y_m: [-0.4, 2.0]
    n: 5
    headings_rad: [0.0, 3.14159]
    plant_paths: [figure_eight]   # also on the true plant: on its GP model the robot cannot keep up with this path (REPORT.md)
    plant_noise_runs: 1
  robustness:                # changes of the true plant (multipliers of the hidden values)
    noise_fracs: [0.0, 0.03, 0.06, 0.1]
    changes:
      motor_one_0.7: &weak_motor {motor_strength: [0.7, 1.0]}   # the anchors (&) are adapt.changes' too
      motor_both_0.7: {motor_strength: [0.7, 0.7]}
      tyre_-5%: &worn_tyres {tyre_radius: [0.95, 0.95]}
      payload_+50%: &payload {payload_frac: 0.5}
      floor_friction_0.5: {floor_friction: 0.5}
      swapped_builds: {mismatch: true}
      torque_limited: &slow_motors {motors: torque_limited}   # the slow motors of earlier runs
    mismatch: {follower_1: follower_4, follower_2: follower_3, follower_3: follower_2, follower_4: follower_1}
    hardest: {motor_strength: [0.7, 0.7], tyre_radius: [0.95, 0.95], payload_frac: 0.5, floor_friction: 0.5, speed_noise_frac: 0.1, mismatch: true}
  ablations:                 # trained by stages 03 (nominal, literal) and 04 (no_action), 2 seeds each
    nominal_seeds: [0, 1]
    literal_seeds: [0, 1]
    no_action_seeds: [0, 1]  # stage 04 then trains 14 jobs, 7 rounds on 2 cores (15 left one core idle a round)

adapt:                       # stage 06: a changed robot, new data, refit, fine-tune (on stage1.eval_robot)
  workers: auto
  changes:                   # four of evaluate.robustness.changes (its anchors) and the first three at once
    motor_one_0.7: *weak_motor
    tyre_-5%: *worn_tyres
    payload_+50%: *payload
    combined: {<<: [*weak_motor, *worn_tyres, *payload]}
    torque_limited: *slow_motors
  new_samples: [0, 25, 50, 100, 200]
  finetune_steps: [0, 2000, 5000]
  finetune_at:               # where every TD3_1 seed is fine-tuned (change: [N, ...]); the rest of the grid
    motor_one_0.7: [25, 100, 200]   # is refit + MPPI only. Each cell costs about 70 s on 2 cores.
  eval_episodes: 1           # noise runs per controller, start and path on the true plant
  refit_iterations: 60
  keep_old: 100
  test_grid_n: 12
  seed: 606
  paths: [figure_eight]

state_gp:                    # stage 07: a GP that sees the robot's state (gp.inputs command_and_twist) against the paper's
  workers: auto
  motors: [webots, torque_limited]   # each motor model's GPs fitted on its own stage-01 samples, scored on its own plant
  td3_motors: [torque_limited]       # TD3_1 also trained in each GP of these motor models ...
  td3_seeds: [0, 1, 2]               # ... on these seeds ...
  td3_dynamics: posterior            # ... in these training dynamics (the report sets them beside stage 03's choice for TD3_1)
  bootstrap: 2000            # resamples of the held-out points for the interval of a one-step error

rl:
  backend: fused             # fused: SB3's TD3/DDPG with a fused update (gptd3/rl/fused.py) | sb3: SB3's own classes

runner: local                # where training jobs run: local processes or ray (docs/sweeps.md; $RAY_ADDRESS picks ray)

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
