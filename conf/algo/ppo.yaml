# PPO learner (paper §III-D; docs/design.md §8): the Walk-These-Ways / rsl_rl settings, TorchRL's
# ClipPPOLoss and GAE, and the adaptation module trained concurrently (paper ref [49]).
name: ppo

# --- rollout and optimisation schedule (rsl_rl / legged_gym, as used by Walk These Ways) ---
# Steps per env per iteration: 24 × 50 Hz ≈ 0.5 s of experience per env; with thousands of
# envs that is ~10^5 samples per update, while keeping the policy fresh (on-policy).
num_steps: 24
# Passes over each rollout: 5 reuses the data without drifting far from the behaviour policy
# (the clip and the KL-adapted lr keep the drift bounded).
num_epochs: 5
# Minibatches per epoch: 4, i.e. 20 gradient steps per iteration. The batch is N·T samples; a
# remainder after the split into 4 equal minibatches is left out of that epoch (as rsl_rl).
num_minibatches: 4

# --- PPO objective (Schulman et al. 2017, the paper's ref [48]) ---
# Ratio clip ε: the standard 0.2. Must lie in (0, 1) so that 1 − ε stays positive.
clip_param: 0.2
# Discount γ = 0.99: a horizon of ~100 steps = 2 s at 50 Hz, several gait cycles.
gamma: 0.99
# GAE λ = 0.95: the usual bias/variance trade-off for locomotion.
lam: 0.95
# Entropy bonus: keeps the Gaussian exploring while the lr adapts (rsl_rl's legged default).
entropy_coef: 0.01
# Weight of the value loss next to the policy loss (networks are separate, so it only sets
# the critic's share of the shared Adam step and of the grad-norm clip).
value_loss_coef: 1.0
# Clip the value prediction to within clip_param of the rollout's value, pessimistic max of
# the clipped and unclipped squared errors (rsl_rl's use_clipped_value_loss).
clip_value_loss: true
# Advantages standardised once over the whole rollout (rsl_rl): scale-free policy steps
# whatever the reward scale.
normalize_advantage: true
# Clip on the global gradient norm of all trained parameters: guards against rare huge
# gradients (a push, a near blow-up) without touching ordinary steps.
max_grad_norm: 1.0

# --- learning rate: Adam, adapted to a KL target (rsl_rl's "adaptive" schedule) ---
# The starting lr of rsl_rl / WTW; the schedule below moves it within a few iterations.
learning_rate: 1.0e-3
# `adaptive`: after each minibatch's forward pass, KL(π_old ‖ π) (analytic, Gaussian) is
# compared with desired_kl: kl > kl_high·desired_kl → lr /= lr_factor; 0 < kl < kl_low·
# desired_kl → lr *= lr_factor; lr stays in [lr_min, lr_max]. `fixed`: lr never changes.
schedule: adaptive
desired_kl: 0.01
# rsl_rl's constants: a factor of 1.5 and a dead band [desired/2, 2·desired] in which lr holds.
lr_factor: 1.5
kl_high: 2.0
kl_low: 0.5
# rsl_rl's bounds: 1e-5 keeps learning alive after a KL spike, 1e-2 keeps Adam stable.
lr_min: 1.0e-5
lr_max: 1.0e-2

# --- policy distribution ---
# Initial std of the state-independent Gaussian (learned as log std). Half rsl_rl / WTW's 1.0:
# on the Go2's 4× stiffer PD (kp 80), 1.0 is too much torque noise to learn from
# (docs/history.md, "Action noise").
init_noise_std: 0.5

# --- networks (paper Fig 4; docs/design.md §8): ELU MLPs ---
networks:
  # Actor: obs history (H·D) + ẑ_p → action mean.
  actor_hidden: [512, 256, 128]
  # Critic: obs history + true z_p (asymmetric actor-critic; it is dropped at deployment).
  critic_hidden: [512, 256, 128]
  # Adaptation module: obs history → ẑ_p (the estimate the actor sees, dim of z_p).
  adaptation_hidden: [256, 128]
  # ELU as in rsl_rl / WTW: smooth, no dead units. Also `relu`, `tanh` for experiments.
  activation: elu
  # Pad each first layer's input with zeros to a multiple of this for its matmul (0: off). The
  # history is 1590 numbers and the actor's and critic's inputs 1595, so a float32 row is not
  # 16-byte aligned, which tensor-core kernels want; 8 makes them 1592 and 1600. Parameters,
  # checkpoints and outputs stay the same, up to the matmul's rounding. 0 here, 8 in
  # experiment=paper (the update 153 -> 122 ms on an H200, docs/benchmarks.md).
  align_inputs: 0

# --- adaptation module (paper ref [49], Ji et al. 2022: concurrent estimator training) ---
adaptation:
  # Weight of MSE(ẑ_p, z_p) in the PPO loss. ẑ_p enters the actor detached, so this loss alone
  # trains the module; the weight only sets its share of the grad-norm clip. Targets are the
  # normalised z_p, so every component (friction ~1, payload ~10 kg, speed ~m/s) counts alike.
  loss_coef: 1.0

# --- observation normalisation (running mean/var, rsl_rl's EmpiricalNormalization) ---
normalization:
  # Normalise the policy input (history) and z_p (critic input and adaptation target).
  # Statistics are frozen during a rollout and its update (so PPO's ratios are exact) and are
  # updated from that rollout at the end of update(). false: identity.
  enabled: true
  # Normalised values are clipped to ±5 σ (IsaacGymEnvs' RunningMeanStd): one outlier (a push,
  # a near blow-up) cannot dominate the first layer.
  clip: 5.0
  # Added to the std (rsl_rl uses 1e-2): a constant input (e.g. a behaviour command held at
  # nominal) does not blow up when it later moves.
  eps: 1.0e-2

# bf16 autocast of the network passes on CUDA (act and update); losses, GAE, log-probs and
# the normalisers stay float32. Off here (fp32 is the reference), on in experiment=paper, where
# with align_inputs it takes the update from 122 to 99 ms on an H200 (docs/benchmarks.md).
# Ignored (with a warning) on CPU.
amp: false
# float32 matmuls on CUDA (torch.set_float32_matmul_precision): `high` lets them run on TF32
# tensor cores (10-bit mantissa products, float32 accumulation). The first layers of these
# networks take the 30-step history of 8192 × 24 samples, so an update is bound by matmul
# arithmetic: TF32 takes about 40 % off it (docs/benchmarks.md, "PPO update"), and PPO's
# gradient noise dwarfs TF32's rounding. `highest`: true float32 (the CPU always is).
matmul_precision: high
# Replay each minibatch step (forward, backward, gradient clipping, Adam) as one CUDA graph.
# Eager, a minibatch is ~1000 small kernels launched from Python (TorchRL's loss, autograd, the
# optimiser) and most of an update's time on a GPU goes to launching them. auto: on CUDA
# (not under multi-GPU training, whose gradient all-reduce runs between backward and step);
# false: eager.
cuda_graph: auto
# torch.compile the minibatch's forward pass and loss (TorchRL's ClipPPOLoss compiles whole,
# without a graph break); autograd then runs the fused backward it derives. Within a CUDA graph
# the step is still ~1000 kernels, each a few microseconds of launch latency on the GPU, and
# the fused ones are far fewer. Off here, on in experiment=paper: with amp and align_inputs the
# update takes 55 ms instead of 99 on an H200 (docs/benchmarks.md). The first update of a
# process pays the compile (~40 s on a CPU core), and fused arithmetic rounds differently from
# the eager ops (relative 1e-7, far below PPO's noise). It also fuses the collection step's
# policy pass (normalisers, padding, casts, ELUs) and its sampling, inside the recorded graph
# (added after the figures above: not yet measured on a GPU).
compile: false
