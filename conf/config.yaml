# Top-level config of `ahc`. Print the composed result with `ahc show [OVERRIDES…]`.
# Each group below is a folder of conf/; pick an option with `group=option`, change a value
# with `group.key=value` (e.g. `curriculum=grid`, `payload=fixed payload.range=[0,12]`).
defaults:
  - curriculum: elo
  - payload: staged
  - gate: "on"        # quoted: YAML reads a bare `on` as true
  - _self_

# Seed of every generator (curricula, simulator randomisation, PPO). Same seed, same run.
seed: 0
# Torch device of the curricula (and, with the later layers, env and learner): `auto` takes
# cuda when it is available and the simulator runs there, else cpu.
device: auto

# The (v_x, ω_z) command grid whose cells are the curricula's tasks (paper §III-A, SPEC §2).
commands:
  # Default limits of SPEC §2: forward speeds up to 4 m/s leave room above the Go2's ~3.5 m/s
  # top speed, so the curriculum, not the grid, decides how far training goes.
  vx_limits: [-2.0, 4.0]     # m/s
  wz_limits: [-3.0, 3.0]     # rad/s
  # The resolution the paper keeps from Walk These Ways: 0.5 m/s × 0.5 rad/s (12 × 12 cells).
  resolution: [0.5, 0.5]
  # Cells initially active: those inside |v_x| <= 1 m/s, |ω_z| <= 1 rad/s (easy walking).
  initial_vx: [-1.0, 1.0]
  initial_wz: [-1.0, 1.0]
  # Lateral speed is not on the grid: uniform in this range for every segment.
  vy_range: [-0.5, 0.5]      # m/s

# The tracking part of the success gate (Eq 11), shared by every curriculum; the energy part
# (Eq 12) lives in the `gate` group.
success:
  # σ = 1 puts the reward's e-folding at 1 m/s (1 rad/s) of error: steep enough to separate a
  # tracked from an untracked command, flat enough to give signal far from it (SPEC's start).
  sigma_x: 1.0
  sigma_z: 1.0
  # γ_v = 0.8 accepts a mean |v_x error| up to about 0.22 m/s; yaw is held to γ_ω = 0.7
  # (about 0.36 rad/s) since WTW's yaw tracking is looser than its forward tracking.
  gamma_v: 0.8
  gamma_w: 0.7
