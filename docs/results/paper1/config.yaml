exp: paper1
profile: paper1
seed: 0
robot:
  link_lengths: [0.114, 0.1389, 0.2484]
  hips:
  - {x: -0.1536, y: 0.1285, theta_z_deg: 39.9}
  - {x: 0.1536, y: 0.1285, theta_z_deg: 129.9}
  - {x: 0.1536, y: -0.1285, theta_z_deg: -39.9}
  - {x: -0.1536, y: -0.1285, theta_z_deg: -129.9}
  mounting: radial
  body_mass: 3.0
  body_size: [0.3, 0.25, 0.06]
  link_masses: [0.06, 0.08, 0.05]
  link_radius: 0.015
  foot_radius: 0.015
  foot_mass: 0.01
  joints:
  - {lower: -1.0472, upper: 1.0472, effort: 15.0, velocity: 6.0}
  - {lower: -1.5708, upper: 1.5708, effort: 15.0, velocity: 6.0}
  - {lower: 0.0, upper: 2.7925, effort: 15.0, velocity: 6.0}
  lateral_friction: 1.0
  spinning_friction: 0.01
  rolling_friction: 0.001
planner:
  gait: {control_rate_hz: 60.0, hip_height: 0.15, foot_reach: 0.17, swing_height: 0.04,
    stride_max: 0.1, cycle_end: canonical, closing_samples: 10, leg_order: miqp}
  qp: {zmp_margin: 0.03, zmp_samples_per_segment: 21}
  miqp:
    stride_fractions: [1.0]
    shift_samples: [15, 20, 25]
    progress_weight: 20.0
    switch_timing: shared
    swing_weight: null
    solver: enumerate
    decide_from: nominal
sim: {physics_hz: 180.0, gravity: 9.81, solver_iterations: 25, actuator: position,
  position_gain: 0.667, velocity_gain: 1.0, friction_anchor: true, friction_erp: 0.4}
datagen: {runs: 400, seed: 0, min_distance: 0.2, max_distance: 1.025, runs_per_job: 10,
  heading_half_width_deg: 180.0}
train:
  backend: jax
  epochs: [100, 500, 1000, 2500, 5000, 7500, 10000]
  batch_size: 1
  learning_rate: 0.001
  n_splits: 4
  n_repeats: 1
  random_state: 1
  seed: 0
  final_model: false
  folds_per_job: 16
  checkpoint_minutes: 10.0
  compile_cache: true
eval:
  start: [0.0, 0.0]
  goal: [0.0, -0.25]
  stop_distance: 0.15
  time_limit: 250.0
  fall_angle: 0.6
  fall_height: 0.05
  stop_rule: algorithm1
  trials: 5
  scip_trials: 5
  seed: 0
  jitter_xy: 0.005
  jitter_joints: 0.01
  target_noise: 0.002
  epochs: 5000
  fold_rule: fixed
  fold: 0
  heldout_pairs: 20
  heldout_seed: 1
report: {dpi: 150, relative_tolerance: 0.5, gif_fps: 10, gif_width: 480, gif_height: 320}
