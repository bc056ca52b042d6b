# Go2 gait-conditioned velocity tracking on flat ground, Walk-These-Ways style (paper §III-D;
# docs/design.md §7).
# Values follow WTW's Go1 config (go1_gym, ref [32]) unless a comment says why they differ.
num_envs: 1024
# 20 s episodes, commands resampled every 10 s: an episode holds two matchups.
episode_length_s: 20.0
resample_s: 10.0
# Policy input: the last H per-step observations (30 = 0.6 s at 50 Hz,
# enough to see one full gait cycle at the slowest commanded step frequency).
history: 30
# Start envs at random points of their first episode so resets (and matchups) spread over
# iterations instead of arriving in one synchronous wave (legged_gym does the same).
random_initial_episode_time: true
# torch.compile the step's arithmetic into a few fused kernels: the action history and clocks,
# the state read-out, Eqs 11-12, the reward terms, the gate's signals, the terminations, the
# in-place bookkeeping (segment sums and verdicts, matchups, segment log, episode sums), o_t and
# the history, the pushes, the resets' writes and the curricula's picks. The random draws stay
# outside, in the order they always ran. With sim.compile and algo.compile, 49 of a step's ~790
# tensor ops besides physics stay eager on the CPU count, each a kernel launch on a GPU
# (benchmarks/profile_step.py).
# Off here, on in experiment=paper (docs/benchmarks.md); fused arithmetic rounds differently
# (~1e-6 relative), and the first step of a process pays the compile.
compile: false

action:
  # Joint targets = default pose + scale · action (WTW: 0.25 rad per unit action).
  scale: 0.25
  # WTW halves the hip (abduction) scale: lateral joints need less range.
  hip_scale_factor: 0.5
  clip: 10.0

gait:
  # Trot: diagonal pairs half a cycle apart, stance half the cycle (WTW's trot command).
  trot_offset: 0.5
  duration: 0.5
  # κ of the contact-schedule smoothing (WTW kappa_gait_probs).
  kappa: 0.07

# Behaviour command b (paper §III-D), sampled uniformly per segment; `nominal` is what
# evaluation uses. Order: body height, step frequency, pitch, roll, swing height, stance
# length, stance width.
behaviour:
  # Height offset from the nominal trunk height (m). Narrower than WTW's [-0.25, 0.15]: a Go2
  # under 10+ kg cannot crouch 25 cm and still trot.
  body_height: [-0.05, 0.05]
  step_frequency: [2.0, 4.0]     # Hz (WTW)
  pitch: [-0.2, 0.2]             # rad; half of WTW's ±0.4, for the same payload reason
  roll: [0.0, 0.0]               # rad (WTW keeps roll at 0)
  swing_height: [0.05, 0.15]     # m; WTW's 0.35 m ceiling is above a loaded Go2's reach
  stance_length: [0.35, 0.45]    # m (WTW)
  stance_width: [0.20, 0.35]     # m; the Go2's hips are 0.19 m apart (WTW: [0.10, 0.45])
  nominal: [0.0, 3.0, 0.0, 0.0, 0.08, 0.40, 0.25]
# Trunk height the body-height command is relative to (m), the Go2's trot height.
base_height_target: 0.30

observation:
  # Scales applied before the history (WTW obs_scales).
  scales:
    lin_vel: 2.0
    ang_vel: 0.25
    dof_pos: 1.0
    dof_vel: 0.05
    body_height: 2.0
    step_frequency: 0.3
    pitch: 0.3
    roll: 0.3
    swing_height: 3.0
    stance_length: 1.0
    stance_width: 1.0
  # Uniform noise amplitude per component, times `level` (WTW noise_scales).
  noise:
    level: 1.0
    gravity: 0.05
    dof_pos: 0.01
    dof_vel: 1.5

rewards:
  # Tracking kernels: exp(-err² / σ) (WTW tracking_sigma).
  tracking_sigma: 0.25
  # Gait-tracking kernels (WTW gait_force_sigma, gait_vel_sigma).
  gait_force_sigma: 100.0
  gait_vel_sigma: 10.0
  # How terms combine. `ji22` (WTW's choice, Ji et al. 2022): r = r_pos · exp(r_neg / σ_neg),
  # penalties scale the reward down instead of making it negative, so falling early never
  # pays. `clip`: max(Σ terms, 0) (legged_gym's only_positive_rewards). `sum`: plain sum.
  combine: ji22
  sigma_neg: 0.02
  # Joint limits soften at this fraction of the range (legged_gym soft_dof_pos_limit).
  soft_dof_pos_limit: 0.9
  # Foot contact counts above this normal force (N); legs collide above `collision_force`.
  contact_force: 1.0
  collision_force: 0.1
  # Scales, multiplied by the control dt as in legged_gym. 0 disables a term. The energy
  # reward r_en (Eq 12) is added with gate.reward_weight when gate.in_reward is true.
  scales:
    tracking_lin_vel: 1.0
    tracking_ang_vel: 0.5
    lin_vel_z: -0.02
    ang_vel_xy: -0.001
    orientation_control: -5.0
    torques: -0.0001
    dof_vel: -0.0001
    dof_acc: -2.5e-7
    collision: -5.0
    action_rate: -0.01
    action_smoothness_2: -0.1
    tracking_contacts_shaped_force: 4.0
    tracking_contacts_shaped_vel: 4.0
    base_height: -10.0
    feet_slip: -0.04
    dof_pos_limits: -10.0
    raibert_heuristic: -10.0
    feet_clearance: -30.0

termination:
  # A fall: trunk contact with the ground, the trunk below this height, or tilt past this angle.
  trunk_contact: true
  min_base_height: 0.12   # m
  max_tilt: 1.0           # rad from upright (57°): well past any recoverable trot posture
  # A physics blow-up: non-finite state or a speed no Go2 reaches. Resets that env only.
  max_base_speed: 20.0    # m/s
  max_joint_speed: 100.0  # rad/s

randomize:
  # Domain randomisation ranges, uniform, resampled at every reset.
  friction: [0.3, 1.5]           # WTW-like range, kept above ice; z_p[0]
  contact_damping: [0.5, 1.0]    # solref damping ratio, < 1 bounces (restitution proxy); z_p[1]
  kp_factor: [0.9, 1.1]
  kd_factor: [0.9, 1.1]
  motor_strength: [0.9, 1.1]
  # Payload centre-of-mass offset from the payload box centre, ± per axis (m).
  payload_com: [0.05, 0.05, 0.02]
  # Pushes: every `push_interval_s`, add a random planar base velocity up to `push_max_vel`.
  push_interval_s: 15.0
  push_max_vel: 0.5
  # Initial state noise: joint offsets (rad) and planar base velocity (m/s); random heading.
  init_joint_noise: 0.1
  init_base_vel: 0.2
  init_random_yaw: true
