"""This layer's config group, ``algo``: the PPO learner's settings as a dataclass (Hydra's
structured configs, in its ConfigStore), and the sizes the checks before a run read.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, field
from typing import Annotated, Literal

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from ahc.config import (
    BadValue,
    config_error,
    get,
    in_range,
    non_negative,
    non_negative_int,
    positive,
    positive_int,
    typed,
    unbounded,
)

Schedule = Literal["adaptive", "fixed"]
# Hidden-layer activations ahc.rl.networks knows (names only: this module must not import torch,
# validation runs on every `ahc show`).
Activation = Literal["elu", "relu", "tanh"]
SCHEDULES = typing.get_args(Schedule)
ACTIVATIONS = typing.get_args(Activation)
# Padding a first layer's input past 64 float32 numbers aligns nothing more, it only pads.
MAX_ALIGN = 64
# A gradient-norm clip or an observation clip at infinity clips nothing: both mean "off".
unbounded("algo.max_grad_norm", "algo.normalization.clip")


def _widths(cfg, key: str) -> list[int]:
    v = get(cfg, key)
    widths = list(v) if OmegaConf.is_list(v) or isinstance(v, list | tuple) else None
    if not widths or any(isinstance(w, bool) or not isinstance(w, int) or w <= 0 for w in widths):
        raise config_error(cfg, f"{key}={v!r}: must be a non-empty list of positive integers (layer widths)")
    return widths


@dataclass
class NetworksCfg:
    """ELU MLPs (paper Fig 4; docs/design.md §8)."""

    actor_hidden: list[int] = field(
        default_factory=lambda: [512, 256, 128]
    )  # obs history + ẑ_p → action mean
    # Obs history + true z_p (asymmetric actor-critic; dropped at deployment) → value.
    critic_hidden: list[int] = field(default_factory=lambda: [512, 256, 128])
    adaptation_hidden: list[int] = field(default_factory=lambda: [256, 128])  # obs history → ẑ_p
    # ELU as in rsl_rl / WTW: smooth, no dead units (relu, tanh for experiments).
    activation: Annotated[str, Activation] = "elu"
    # Pad each first layer's input with zeros to a multiple of this (0: off), so that a float32
    # row is 16-byte aligned as tensor cores want (1590 → 1592); outputs stay the same up to the
    # matmul's rounding. 8 in experiment=paper (docs/benchmarks.md, "The throughput levers measured").
    align_inputs: int = 0

    def __post_init__(self) -> None:
        for key in ("actor_hidden", "critic_hidden", "adaptation_hidden"):
            _widths(self, key)
        align = non_negative_int(self, "align_inputs")
        if align > MAX_ALIGN:
            raise BadValue(
                f"align_inputs={align}: at most {MAX_ALIGN} (a 256-byte row of float32, past "
                "any alignment a matmul kernel asks for; 8 is what tensor cores want)"
            )


@dataclass
class AdaptationCfg:
    """The adaptation module, trained concurrently with PPO (paper ref [49], Ji et al. 2022)."""

    # Weight of MSE(ẑ_p, z_p) in the loss; ẑ_p enters the actor detached, so this alone trains the
    # module and the weight sets only its share of the grad-norm clip (targets normalised z_p).
    loss_coef: float = 1.0

    def __post_init__(self) -> None:
        non_negative(self, "loss_coef")


@dataclass
class NormalizationCfg:
    """Running mean/var of the policy input and of z_p (rsl_rl's EmpiricalNormalization), frozen
    during a rollout and its update (so that PPO's ratios are exact), updated after it."""

    enabled: bool = True  # false: identity
    clip: float = 5.0  # ±5 σ (IsaacGymEnvs' RunningMeanStd): one outlier cannot dominate the first layer
    # Added to the std (rsl_rl's 1e-2): an input held constant (a behaviour command at nominal)
    # does not blow up when it later moves.
    eps: float = 1.0e-2

    def __post_init__(self) -> None:
        positive(self, "clip")
        positive(self, "eps")


@dataclass
class PpoCfg:
    """PPO (paper §III-D; docs/design.md §8): the Walk-These-Ways / rsl_rl settings, TorchRL's
    ClipPPOLoss and GAE, and the adaptation module trained concurrently."""

    name: Annotated[str, Literal["ppo"]] = "ppo"
    # Steps per env per iteration: 24 × 50 Hz ≈ 0.5 s of experience, ~10^5 samples per update
    # with thousands of envs, and the policy stays fresh (on-policy).
    num_steps: int = 24
    num_epochs: int = 5  # passes over each rollout: reuse without drifting far from the behaviour policy
    # Minibatches per epoch (20 gradient steps an iteration); a remainder of the N·T samples after
    # the split is left out of that epoch (as rsl_rl).
    num_minibatches: int = 4
    clip_param: float = 0.2  # the ratio clip ε (Schulman et al. 2017): the standard 0.2, in (0, 1)
    gamma: float = 0.99  # a horizon of ~100 steps = 2 s at 50 Hz, several gait cycles
    lam: float = 0.95  # GAE λ: the usual bias/variance trade-off for locomotion
    entropy_coef: float = 0.01  # keeps the Gaussian exploring while the lr adapts (rsl_rl's legged default)
    # The value loss's weight: the networks are separate, so it sets only the critic's share of
    # the Adam step and of the grad-norm clip.
    value_loss_coef: float = 1.0
    # The value prediction clipped to within clip_param of the rollout's, the pessimistic max of
    # the clipped and unclipped errors (rsl_rl's use_clipped_value_loss).
    clip_value_loss: bool = True
    normalize_advantage: bool = True  # standardised once over the rollout (rsl_rl): scale-free steps
    # The global gradient norm's clip: guards against rare huge gradients (a push, a near
    # blow-up) without touching ordinary steps.
    max_grad_norm: float = 1.0
    learning_rate: float = (
        1.0e-3  # Adam's starting lr (rsl_rl / WTW); the schedule moves it within a few iterations
    )
    # adaptive (rsl_rl's): after each minibatch's forward pass, the analytic KL(π_old ‖ π) against
    # desired_kl: above kl_high × desired_kl lr /= lr_factor, in (0, kl_low × desired_kl) lr *=
    # lr_factor, within [lr_min, lr_max]; fixed: lr never changes.
    schedule: Annotated[str, Schedule] = "adaptive"
    desired_kl: float = 0.01
    lr_factor: float = 1.5  # rsl_rl's factor and dead band [desired/2, 2 desired] in which lr holds
    kl_high: float = 2.0
    kl_low: float = 0.5
    lr_min: float = 1.0e-5  # rsl_rl's bounds: 1e-5 keeps learning alive after a KL spike,
    lr_max: float = 1.0e-2  # 1e-2 keeps Adam stable
    # The state-independent Gaussian's initial std (learned as log std): half rsl_rl / WTW's 1.0,
    # too much torque noise on the Go2's 4× stiffer PD (docs/history.md, "Action noise").
    init_noise_std: float = 0.5
    networks: NetworksCfg = field(default_factory=NetworksCfg)
    adaptation: AdaptationCfg = field(default_factory=AdaptationCfg)
    normalization: NormalizationCfg = field(default_factory=NormalizationCfg)
    # bf16 autocast of the network passes on CUDA (losses, GAE, log-probs and normalisers stay
    # float32); on in experiment=paper (docs/benchmarks.md, "PPO update"); ignored, with a warning, on a CPU.
    amp: bool = False
    # float32 matmuls on CUDA (torch.set_float32_matmul_precision): high runs them on TF32 tensor
    # cores, ~40 % off an update bound by matmul arithmetic, far below PPO's gradient noise
    # (docs/benchmarks.md, "PPO update"); highest: true float32 (the CPU always is).
    matmul_precision: Annotated[str, Literal["highest", "high", "medium"]] = "high"
    # Replay each minibatch step (forward, backward, clipping, Adam: ~1000 small kernels launched
    # from Python) as one CUDA graph. auto: on CUDA but not under multi-GPU training (its
    # all-reduce runs between backward and step); false: eager.
    cuda_graph: Annotated[bool | str, Literal["auto", True, False]] = "auto"
    # torch.compile the minibatch's forward pass and loss (and the collection step's policy pass),
    # fusing its ~1000 kernels: on in experiment=paper (docs/benchmarks.md, "The throughput levers
    # measured"). A process's first update pays the compile (~40 s on a CPU core); fused arithmetic
    # rounds differently (~1e-7).
    compile: bool = False

    def __post_init__(self) -> None:
        for key in ("num_steps", "num_epochs", "num_minibatches"):
            positive_int(self, key)
        # 1 - ε must stay positive for the ratio clip (TorchRL clips the log-ratio at log1p(-ε)).
        in_range(self, "clip_param", 0.0, 1.0, open_lo=True, open_hi=True)
        in_range(self, "gamma", 0.0, 1.0, open_lo=True)
        in_range(self, "lam", 0.0, 1.0)
        non_negative(self, "entropy_coef")
        # A zero value loss would leave the critic untrained and GAE meaningless.
        positive(self, "value_loss_coef")
        positive(self, "max_grad_norm")
        lr_min, lr_max = positive(self, "lr_min"), positive(self, "lr_max")
        if lr_min > lr_max:
            raise BadValue(f"lr_min={lr_min:g} > lr_max={lr_max:g}: must be lr_min <= lr_max")
        in_range(self, "learning_rate", lr_min, lr_max)
        positive(self, "desired_kl")
        factor = positive(self, "lr_factor")
        if factor <= 1.0:
            raise BadValue(f"lr_factor={factor:g}: must be > 1")
        low, high = positive(self, "kl_low"), positive(self, "kl_high")
        if not low < high:
            raise BadValue(f"kl_low={low:g}, kl_high={high:g}: must be kl_low < kl_high")
        positive(self, "init_noise_std")


ConfigStore.instance().store(group="algo", name="ppo", node=PpoCfg)


def check_ppo(cfg: DictConfig, root: str = "algo") -> DictConfig:
    """The PPO settings under ``root`` of ``cfg`` checked (raises ConfigError on the first bad one)
    and returned typed: a composed config's, or a mapping a program or a test built."""
    return typed(cfg, root, PpoCfg)


# --- sizes, for the memory and disk checks before a run (ahc.preflight) ----------------------


def parameter_count(cfg: DictConfig, obs_dim: int, priv_dim: int, action_dim: int) -> int:
    """Weights and biases of the three networks (ahc.rl.networks): actor [history, ẑ_p] → action
    mean (and a log std per action), critic [history, z_p] → V, adaptation history → ẑ_p."""
    net = cfg.algo.networks

    def mlp(n_in: int, hidden, n_out: int) -> int:
        widths = [n_in, *map(int, hidden), n_out]
        return sum((a + 1) * b for a, b in zip(widths[:-1], widths[1:], strict=True))

    return (
        mlp(obs_dim + priv_dim, net.actor_hidden, action_dim)
        + action_dim
        + mlp(obs_dim + priv_dim, net.critic_hidden, 1)
        + mlp(obs_dim, net.adaptation_hidden, priv_dim)
    )


# Bytes per parameter while learning: the float32 weight, its gradient and Adam's two moments.
LEARNING_BYTES_PER_PARAMETER = 16
# Copies of each float32 observation history per env per rollout step: the rollout's obs and
# final_obs, and the flattened batch and minibatch gathered from them during the update; 3.5
# fits the peak memory measured on a CPU (docs/benchmarks.md, "Memory per env").
OBS_COPIES = 3.5
# Float32 numbers per hidden unit per minibatch sample in the update (activations and their
# gradients), measured the same way.
ACTIVATION_COPIES = 2.5


def learner_bytes(cfg: DictConfig, num_envs: int, obs_dim: int, priv_dim: int, action_dim: int) -> int:
    """The PPO learner's memory for ``num_envs`` envs of ``obs_dim`` inputs (history included):
    the rollout and its minibatches, the update's activations, and the networks with Adam."""
    a = cfg.algo
    steps, minibatches = int(a.num_steps), int(a.num_minibatches)
    hidden = sum(
        int(w) for k in ("actor_hidden", "critic_hidden", "adaptation_hidden") for w in a.networks[k]
    )
    # obs copies, activations, and z_p, action, its mean (twice) and five scalars per step
    per_step = (
        OBS_COPIES * obs_dim + ACTIVATION_COPIES * hidden / minibatches + 2 * (priv_dim + action_dim) + 5
    )
    params = parameter_count(cfg, obs_dim, priv_dim, action_dim)
    return int(4 * steps * per_step * num_envs) + LEARNING_BYTES_PER_PARAMETER * params
