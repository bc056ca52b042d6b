# Top-level config of `ahc`. Print the composed result with `ahc show [OVERRIDES…]`.
# Each group below is a folder of conf/ or a dataclass in code (docs/design.md §1); pick an option
# with `group=option`, change a value with `group.key=value` (e.g. `curriculum=grid`,
# `payload=fixed payload.range=[0,12]`).
defaults:
  - curriculum: elo
  - payload: staged
  - gate: "on"        # quoted: YAML reads a bare `on` as true
  - robot: go2
  # How joint targets become torques (ahc/envs/config.py): ideal_pd (the first study's PD
  # servos), network (the paper's: an actuator network file of yours), dc_motor (PD in the Go2's
  # torque-speed envelope).
  - actuator: ideal_pd
  - sim: mujoco
  - env: velocity
  - algo: ppo
  # The training loop (ahc/training_config.py: iterations, checkpoints, logging, CUDA graph).
  - train: default
  # Settings of `ahc eval` (ahc/eval/config.py: protocols, trials, video), not read by training.
  - eval: default
  # Settings of `ahc play` (ahc/play/config.py: port, envs, slider ranges), not read by training.
  - play: default
  # Settings of `ahc ablate` and `ahc report` (read by those commands, not by training).
  - ablate: default
  - report: default
  # Where training's scalars go besides metrics.csv (ahc/loggers.py): tensorboard, csv, wandb,
  # mlflow or none, through TorchRL's loggers.
  - logger: tensorboard
  # The types and checks of this file's `commands` and `success` (ahc/curriculum/config.py).
  - commands_schema@commands
  - success_schema@success
  - _self_
  # Named variants (conf/variant/): `ahc`, the default, changes nothing; `ahc_wo_gate` and
  # `wtw` are the paper's ablation and baseline, so `ahc ablate paper` can sweep them. After
  # _self_, so that a variant's values (wtw's success.rule) win over this file's.
  - variant: ahc
  # Size presets (conf/experiment/): `quick` for a CPU, `paper` for a GPU. When none is named,
  # `ahc train` / `ahc show` pick quick without CUDA + MuJoCo Warp and paper with them.
  - experiment: null
  # A preset's keys of one option of a group (conf/experiment/<preset>/<group>/<option>.yaml),
  # merged only when that option is chosen: a typed option refuses a key it lacks, and a variant
  # or the command line may choose another option than the preset's (docs/design.md §1).
  - optional experiment@sim: ${experiment}/sim/${sim}
  - optional experiment@payload: ${experiment}/payload/${payload}
  - optional experiment@curriculum: ${experiment}/curriculum/${curriculum}

# Seed of every generator (curricula, simulator randomisation, PPO). Same seed, same run.
seed: 0
# Torch device of the curricula (and, with the later layers, env and learner): `auto` takes
# cuda when it is available and the simulator runs there, else cpu.
device: auto
# Torch intra-op threads on CPU. 1: the simulator's threads own the cores (two made small
# tensor ops ~100× slower on 2 cores: docs/history.md). Raise it on machines with many cores.
torch_threads: 1

# The (v_x, ω_z) command grid whose cells are the curricula's tasks (paper §III-A,
# docs/design.md §2).
commands:
  # Forward speeds up to 4 m/s leave room above the Go2's ~3.5 m/s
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
  # tracked from an untracked command, flat enough to give signal far from it.
  sigma_x: 1.0
  sigma_z: 1.0
  # γ_v = 0.8 accepts a mean |v_x error| up to about 0.22 m/s; yaw is held to γ_ω = 0.7
  # (about 0.36 rad/s) since WTW's yaw tracking is looser than its forward tracking.
  gamma_v: 0.8
  gamma_w: 0.7
  # Which test decides a matchup. `ahc`: Eq 11 on v_x and ω_z with γ_v, γ_ω above (and Eq 12
  # when gate.in_success). `wtw`: Walk-These-Ways' own test (go1_gym RewardThresholdCurriculum,
  # thresholds from its scripts/train.py): its Gaussian kernels on the v_xy and ω_z errors
  # (env.rewards.tracking_sigma) and its two contact-schedule terms, each summed over the
  # segment and divided by the nominal segment length, above the thresholds below. The `wtw`
  # variant uses it, so that the baseline is WTW's curriculum as its authors ran it.
  rule: ahc
  wtw:
    tracking_lin_vel: 0.8
    tracking_ang_vel: 0.7
    tracking_contacts_shaped_force: 0.9
    tracking_contacts_shaped_vel: 0.9

# Data-parallel training over the GPUs of a node (torch.distributed; README "Multi-GPU and
# sweeps"). `distributed=true` starts `nproc_per_node` ranks itself (torch.distributed.run,
# standalone) from the run folder's job; `torchrun --nproc_per_node=K -m ahc.cli train ...`
# makes every process a rank whatever this says. `env.num_envs` is the total over ranks (each
# rank steps num_envs / K envs, which must divide). Ranks are seeded apart (rank 0 keeps `seed`)
# and share one network (rank 0's initialisation, gradients averaged), one normaliser and one
# curriculum (matchup counts summed over ranks before every update); rank 0 alone writes the
# run folder. A checkpoint holds every rank's env, simulator and random state (rank 0's at its
# top level, the others' under `ranks`), so `resume=` with the same number of ranks continues
# exactly; with another number, networks, optimiser and curricula are restored and the envs
# start afresh. NCCL carries CUDA tensors, gloo CPU ones (and every collective on a CPU-only
# machine, e.g. CI's 2-process test).
distributed: false
# Ranks `distributed=true` starts: auto = the CUDA devices this process sees (a Slurm job's
# allocation, a pinned sweep job's CUDA_VISIBLE_DEVICES); an integer N on a CPU runs N
# gloo processes.
nproc_per_node: auto

# `resume=RUN_DIR` continues a killed run from its latest checkpoint, in the same folder.
resume: null
# Where run folders go (relative to the working directory).
run_root: runs

hydra:
  run:
    dir: ${run_root}/${now:%Y-%m-%d_%H-%M-%S}_${curriculum.name}_gate-${gate.in_success}_s${seed}
  sweep:
    dir: ${run_root}/sweep_${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  job:
    # The log file is RUN/train.log (Hydra names it after the job).
    name: train
    chdir: false
    config:
      override_dirname:
        exclude_keys: [resume, experiment, run_root, train.iterations, distributed, nproc_per_node]
