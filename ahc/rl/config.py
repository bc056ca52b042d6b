"""Validators of this layer's config groups (registered with ahc.config.register_validator).

The ``algo`` group (``conf/algo/ppo.yaml``): every bad value is one :class:`ConfigError` line
naming the key, the value and the expected range.
"""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from ahc.config import (
    auto_or_boolean,
    boolean,
    get,
    in_range,
    non_negative,
    non_negative_int,
    one_of,
    positive,
    positive_int,
    register_validator,
    unbounded,
)
from ahc.errors import ConfigError

SCHEDULES = ("adaptive", "fixed")
# Hidden-layer activations ahc.rl.networks knows (names only: this module must not import torch,
# validation runs on every `ahc show`).
ACTIVATIONS = ("elu", "relu", "tanh")
# Padding a first layer's input past 64 float32 numbers aligns nothing more, it only pads.
MAX_ALIGN = 64
# A gradient-norm clip or an observation clip at infinity clips nothing: both mean "off".
unbounded("algo.max_grad_norm", "algo.normalization.clip")


def _widths(cfg: DictConfig, key: str) -> list[int]:
    v = get(cfg, key)
    widths = list(v) if OmegaConf.is_list(v) or isinstance(v, list | tuple) else None
    if not widths or any(isinstance(w, bool) or not isinstance(w, int) or w <= 0 for w in widths):
        raise ConfigError(f"{key}={v!r}: must be a non-empty list of positive integers (layer widths)")
    return widths


def check_ppo(cfg: DictConfig, root: str = "algo") -> None:
    """Check the PPO settings under ``root`` of ``cfg`` (raises ConfigError on the first bad one)."""
    k = f"{root}."
    for key in ("num_steps", "num_epochs", "num_minibatches"):
        positive_int(cfg, k + key)
    # 1 - ε must stay positive for the ratio clip (TorchRL clips the log-ratio at log1p(-ε)).
    in_range(cfg, k + "clip_param", 0.0, 1.0, open_lo=True, open_hi=True)
    in_range(cfg, k + "gamma", 0.0, 1.0, open_lo=True)
    in_range(cfg, k + "lam", 0.0, 1.0)
    non_negative(cfg, k + "entropy_coef")
    # A zero value loss would leave the critic untrained and GAE meaningless.
    positive(cfg, k + "value_loss_coef")
    boolean(cfg, k + "clip_value_loss")
    boolean(cfg, k + "normalize_advantage")
    positive(cfg, k + "max_grad_norm")
    lr_min, lr_max = positive(cfg, k + "lr_min"), positive(cfg, k + "lr_max")
    if lr_min > lr_max:
        raise ConfigError(f"{k}lr_min={lr_min:g} > {k}lr_max={lr_max:g}: must be lr_min <= lr_max")
    in_range(cfg, k + "learning_rate", lr_min, lr_max)
    one_of(cfg, k + "schedule", SCHEDULES)
    positive(cfg, k + "desired_kl")
    factor = positive(cfg, k + "lr_factor")
    if factor <= 1.0:
        raise ConfigError(f"{k}lr_factor={factor:g}: must be > 1")
    low, high = positive(cfg, k + "kl_low"), positive(cfg, k + "kl_high")
    if not low < high:
        raise ConfigError(f"{k}kl_low={low:g}, {k}kl_high={high:g}: must be kl_low < kl_high")
    positive(cfg, k + "init_noise_std")
    for key in ("actor_hidden", "critic_hidden", "adaptation_hidden"):
        _widths(cfg, k + "networks." + key)
    one_of(cfg, k + "networks.activation", ACTIVATIONS)
    align = non_negative_int(cfg, k + "networks.align_inputs")
    if align > MAX_ALIGN:
        raise ConfigError(
            f"{k}networks.align_inputs={align}: at most {MAX_ALIGN} (a 256-byte row of float32, past "
            "any alignment a matmul kernel asks for; 8 is what tensor cores want)"
        )
    non_negative(cfg, k + "adaptation.loss_coef")
    boolean(cfg, k + "normalization.enabled")
    positive(cfg, k + "normalization.clip")
    positive(cfg, k + "normalization.eps")
    boolean(cfg, k + "amp")
    boolean(cfg, k + "compile")
    one_of(cfg, k + "matmul_precision", ("highest", "high", "medium"))
    auto_or_boolean(cfg, k + "cuda_graph")


@register_validator
def validate_algo(cfg: DictConfig) -> None:
    # Until conf/config.yaml lists the `algo` group, configs without it are left alone.
    if OmegaConf.select(cfg, "algo") is None:
        return
    name = one_of(cfg, "algo.name", ("ppo",))
    if name == "ppo":
        check_ppo(cfg)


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
