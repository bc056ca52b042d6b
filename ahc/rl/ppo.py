"""PPO with concurrent adaptation-module training (paper §III-D, refs [48], [49]; docs/design.md §8).

The training loop steps a batched torch env itself (like rsl_rl) and drives this learner::

    ppo = PPO(cfg.algo, H * D, 5, 12, N, dev, seed=cfg.seed)
    for it in range(iterations):
        for t in range(ppo.num_steps):
            action, log_prob, value = ppo.act(obs, priv)
            result = env.step(action)  # a StepResult: reward, terminated, …, the next obs, priv
            ppo.store(t, Transition(obs, priv, action, log_prob, value, result))
            obs, priv = result.obs, result.priv
        stats = ppo.update(obs, priv)

Rollout storage: a preallocated TensorDict of batch shape [T, N] on the device (keys ``obs``
(T, N, H·D), ``priv`` (T, N, P), ``action`` and ``loc`` (the behaviour mean) (T, N, A),
``action_log_prob``, ``state_value``, ``reward`` (T, N), ``terminated``, ``truncated`` (T, N)
bool; ``final_obs``/``final_priv`` when the loop provides them). Entry t holds the observation
the action was taken in and what the step that followed returned.

Time-outs: a truncated step is bootstrapped, a terminated one is not. After an auto-reset the
next observation belongs to the new episode, so the value of the pre-reset state s_{t+1} is not
in the rollout. If the step's result holds the pre-reset observation (``final_obs``,
``final_priv``), update() evaluates V(s_{t+1}) on the truncated entries (one batched critic pass
over those entries only; selecting them costs one host sync per update). Otherwise V(s_t), the
value of the state the last action was taken in, stands in for it: rsl_rl's ``rewards +=
γ·V(s_t)·time_outs``, one step apart and nearly the same. GAE is then TorchRL's
(:func:`gae`): δ_t = r_t + γ(1 − terminated_t)·V_next_t − V_t, with V_next_t the bootstrap
value at a truncation, and the traces cut at terminated or truncated.

Normalisation statistics are frozen while a rollout is collected and optimised on (so that the
stored log-probs are exactly the behaviour policy's and the first ratio is 1) and are merged
with that rollout at the end of :meth:`PPO.update`.

Host synchronisation: none in :meth:`act`, :meth:`store` or inside the minibatch loop (the lr is
a device tensor adapted in place; Adam is fused and takes it as a tensor); :meth:`update` syncs
once to return its statistics as floats (and once more to select truncated entries when final
observations were stored).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
from types import SimpleNamespace
from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F
from omegaconf import DictConfig, OmegaConf

from ahc import distributed
from ahc.errors import ConfigError
from ahc.generators import generator_state, load_generator_state, make_generator
from ahc.rl._torchrl import (
    ClipPPOLoss,
    IndependentNormal,
    ProbabilisticTensorDictModule,
    TensorDict,
    ValueOperator,
    generalized_advantage_estimate,
)
from ahc.rl.config import check_ppo
from ahc.rl.networks import ActorCritic, PolicyInference

if TYPE_CHECKING:
    from ahc.envs.task import StepResult

log = logging.getLogger(__name__)

# Statistics returned by update(), in the order they are accumulated.
STATS = (
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clip_fraction",
    "value_clip_fraction",
    "explained_variance",
    "adaptation_mse",
    "grad_norm",
)


class _ClipPPOLoss(ClipPPOLoss):
    """TorchRL's ClipPPOLoss without its two per-minibatch host syncs on CUDA.

    1. ``PPOLoss._get_entropy`` tests ``entropy.isfinite().all()`` in Python on every call, to
       fall back to a Monte-Carlo estimate. The policy here is a diagonal Gaussian whose
       analytic entropy is finite for any finite log std: the check and fallback are dropped.
    2. ``PPOLoss.loss_critic`` tests ``if self.clip_value:``, a 0-dim tensor buffer on the
       device. The threshold is kept as a Python float instead (``clamp`` takes either).

    Everything else (ratio clip, entropy bonus, clipped value loss, statistics) is TorchRL's.
    """

    def __init__(self, *args, clip_value: float | None = None, **kwargs):
        super().__init__(*args, clip_value=clip_value, **kwargs)
        if clip_value is not None:
            del self._buffers["clip_value"]
            self.clip_value = float(clip_value)

    def _get_entropy(self, dist, adv_shape):
        return dist.entropy().unsqueeze(-1)


def gaussian_kl(loc_old, std_old, loc, std) -> torch.Tensor:
    """KL(N(loc_old, std_old) ‖ N(loc, std)) summed over the action dimension (rsl_rl's KL)."""
    return (
        torch.log(std / std_old) + (std_old.square() + (loc_old - loc).square()) / (2.0 * std.square()) - 0.5
    ).sum(-1)


def adapt_lr(lr: torch.Tensor, kl: torch.Tensor, cfg) -> torch.Tensor:
    """rsl_rl's adaptive schedule (``PPO.update``, schedule="adaptive"), as device tensor ops.

    kl > kl_high·desired → lr / factor (floored at lr_min); 0 < kl < kl_low·desired →
    lr · factor (capped at lr_max); otherwise unchanged. ``cfg``: the ``algo`` settings
    (``desired_kl``, ``kl_high``, ``kl_low``, ``lr_factor``, ``lr_min``, ``lr_max``).
    """
    target = cfg.desired_kl
    down = kl > target * cfg.kl_high
    up = (kl < target * cfg.kl_low) & (kl > 0)
    lowered = (lr / cfg.lr_factor).clamp(min=cfg.lr_min)
    raised = (lr * cfg.lr_factor).clamp(max=cfg.lr_max)
    return torch.where(down, lowered, torch.where(up, raised, lr))


def gae(
    reward: torch.Tensor,
    value: torch.Tensor,
    last_value: torch.Tensor,
    terminated: torch.Tensor,
    truncated: torch.Tensor,
    bootstrap_value: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """GAE (Schulman et al. 2016) over a [T, N] rollout with auto-reset envs, by TorchRL's estimator.

    ``value[t]`` = V(s_t); ``last_value`` (N,) = V of the observation after the last step;
    ``bootstrap_value[t]`` = V of the pre-reset state reached by step t, read where
    ``truncated[t]`` (a time-out is bootstrapped, a termination is not). Returns (advantage,
    value_target), each (T, N).
    """
    next_value = torch.cat([value[1:], last_value[None]], dim=0)
    # After a reset, value[t + 1] is the new episode's; a time-out bootstraps from the old one.
    next_value = torch.where(truncated, bootstrap_value, next_value)
    adv, target = generalized_advantage_estimate(
        gamma,
        lam,
        value.unsqueeze(-1),
        next_value.unsqueeze(-1),
        reward.unsqueeze(-1),
        (terminated | truncated).unsqueeze(-1),  # TorchRL's `done`: cuts the λ-trace
        terminated.unsqueeze(-1),  # TorchRL's `terminated`: no bootstrap
        time_dim=0,
    )
    return adv.squeeze(-1), target.squeeze(-1)


def _namespace(node):
    """Plain attributes for the hot loop: an OmegaConf lookup costs ~µs, ~250 per update."""
    if isinstance(node, dict):
        return SimpleNamespace(**{k: _namespace(v) for k, v in node.items()})
    return node


def _algo_cfg(cfg) -> DictConfig:
    """Accept the ``algo`` node or a plain mapping; validate it (one-line ConfigError)."""
    node = cfg if isinstance(cfg, DictConfig) else OmegaConf.create(cfg)
    check_ppo(OmegaConf.create({"algo": node}))
    return node


# Eager minibatch steps before the update graph is recorded (lazy allocations happen there:
# gradients, the optimiser's moments, cuBLAS workspaces).
GRAPH_WARMUP_STEPS = 3


@dataclasses.dataclass
class Transition:
    """One collection step, as :meth:`PPO.store` records it: the observation the action was taken
    in, what :meth:`PPO.act` returned for it and what the env step returned (``result``, the
    task's :class:`~ahc.envs.task.StepResult`: ``reward``, ``terminated`` (a fall: no bootstrap)
    and ``truncated`` (a time-out: bootstrapped), each (N,), and ``final_obs`` (N, H·D) /
    ``final_priv`` (N, P), the observation the step reached before any reset, or None: a
    time-out then bootstraps from ``value``, rsl_rl's approximation)."""

    obs: torch.Tensor
    priv: torch.Tensor
    action: torch.Tensor
    log_prob: torch.Tensor
    value: torch.Tensor
    result: StepResult


def _update_graph_wanted(mode, device: torch.device) -> bool:
    """``algo.cuda_graph``: auto (on CUDA), true (required: an error elsewhere) or false."""
    if mode is True and device.type != "cuda":
        raise ConfigError(f"algo.cuda_graph=true needs CUDA; the learner is on {device}: use auto or false")
    return device.type == "cuda" and mode is not False


class PPO:
    """Clipped PPO + adaptation module, on one device, for a fixed number of envs.

    Args:
        cfg: the ``algo`` config node (:class:`ahc.rl.config.PpoCfg`).
        obs_dim: size of the flattened observation history (H·D).
        priv_dim: size of z_p.
        action_dim: size of the action.
        num_envs: N, the number of envs stepped in parallel (the storage is [num_steps, N]).
        device: where networks, storage and computations live.
        seed: seeds the network initialisation, the action noise and the minibatch shuffles
            (default: drawn from the global torch RNG).
    """

    def __init__(
        self,
        cfg,
        obs_dim: int,
        priv_dim: int,
        action_dim: int,
        num_envs: int,
        device: torch.device | str = "cpu",
        *,
        seed: int | None = None,
    ):
        self.cfg = _algo_cfg(cfg)
        # The same values as plain attributes (read every minibatch).
        self.hp = cfg = _namespace(OmegaConf.to_container(self.cfg, resolve=True))
        self.device = torch.device(device)
        self.num_envs, self.num_steps = int(num_envs), int(cfg.num_steps)
        batch = self.num_envs * self.num_steps
        if batch < cfg.num_minibatches:
            raise ConfigError(
                f"algo.num_minibatches={cfg.num_minibatches}: more than the {batch} samples per rollout "
                f"({self.num_envs} envs × {self.num_steps} steps)"
            )
        self.minibatch_size = batch // cfg.num_minibatches
        # Without a seed, draw one from the global torch RNG (which the caller seeded): runs with
        # different global seeds still get different initialisations and noise.
        self.seed = int(torch.randint(torch.iinfo(torch.int64).max, ()).item()) if seed is None else int(seed)

        # Initialise from the seed without touching the caller's global RNG.
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            self.ac = ActorCritic(cfg, obs_dim, priv_dim, action_dim)
        self.ac.to(self.device)
        self.generator = make_generator(self.seed, self.device)

        self.amp = bool(cfg.amp) and self.device.type == "cuda"
        if self.device.type == "cuda":
            # Process-wide (torch has no per-module switch); only float32 CUDA matmuls change.
            torch.set_float32_matmul_precision(str(cfg.matmul_precision))
        if cfg.amp and not self.amp:
            log.warning("algo.amp=true is ignored on %s: bf16 autocast is used on CUDA only", self.device)

        self.use_update_graph = _update_graph_wanted(cfg.cuda_graph, self.device)
        self.optimizer = torch.optim.Adam(
            self.ac.trained_parameters(),
            lr=self._lr_tensor(cfg.learning_rate),
            fused=True,
            # Its step counters on the device, so that a CUDA graph can hold the step.
            capturable=self.use_update_graph,
        )
        self._graph_warm = 0
        self._update_graph: torch.cuda.CUDAGraph | None = None
        self.loss = self._make_loss(cfg)
        self._losses = torch.compile(self._forward_losses) if cfg.compile else self._forward_losses
        self._policy = torch.compile(self._policy_eager) if cfg.compile else self._policy_eager
        self._sample = torch.compile(self._sample_eager) if cfg.compile else self._sample_eager
        self.storage = self._make_storage(obs_dim, priv_dim, action_dim)
        self._act_loc: torch.Tensor | None = None
        self._has_final = [False] * self.num_steps

    # --- construction ----------------------------------------------------------------------

    def _lr_tensor(self, value: float) -> torch.Tensor:
        # A device tensor: the KL schedule changes it in place with no host round trip, and
        # fused Adam reads it on the device.
        return torch.tensor(float(value), device=self.device)

    def _make_loss(self, cfg) -> ClipPPOLoss:
        # The actor forward (normalise → adapt → MLP) runs in update(), which needs its mean for
        # the KL and ẑ_p for the adaptation loss; the loss gets the distribution head only and
        # builds the Gaussian from the ``loc``/``scale`` entries it is given.
        head = ProbabilisticTensorDictModule(
            in_keys=["loc", "scale"],
            out_keys=["action"],
            distribution_class=IndependentNormal,
            # torch.distributions' argument checks are a host sync each.
            distribution_kwargs={"validate_args": False},
        )
        critic = ValueOperator(self.ac.critic, in_keys=["obs_n", "priv_n"], out_keys=["state_value"])
        loss = _ClipPPOLoss(
            head,
            critic,
            clip_epsilon=float(cfg.clip_param),
            entropy_bonus=True,
            entropy_coeff=float(cfg.entropy_coef),
            critic_coeff=float(cfg.value_loss_coef),
            # rsl_rl's squared error (TorchRL's default is smooth L1).
            loss_critic_type="l2",
            # Standardised once over the whole rollout in update() instead (rsl_rl).
            normalize_advantage=False,
            clip_value=float(cfg.clip_param) if cfg.clip_value_loss else None,
            # Plain modules: Adam steps self.ac's parameters directly.
            functional=False,
            device=self.device,
        )
        loss.set_keys(
            action="action", sample_log_prob="action_log_prob", value="state_value", advantage="advantage"
        )
        return loss

    def _make_storage(self, obs_dim: int, priv_dim: int, action_dim: int) -> TensorDict:
        T, N, dev = self.num_steps, self.num_envs, self.device
        f32 = dict(device=dev, dtype=torch.float32)
        return TensorDict(
            {
                "obs": torch.zeros(T, N, obs_dim, **f32),
                "priv": torch.zeros(T, N, priv_dim, **f32),
                "action": torch.zeros(T, N, action_dim, **f32),
                "loc": torch.zeros(T, N, action_dim, **f32),
                "action_log_prob": torch.zeros(T, N, **f32),
                "state_value": torch.zeros(T, N, **f32),
                "reward": torch.zeros(T, N, **f32),
                "terminated": torch.zeros(T, N, device=dev, dtype=torch.bool),
                "truncated": torch.zeros(T, N, device=dev, dtype=torch.bool),
            },
            batch_size=[T, N],
            device=dev,
        )

    def _autocast(self):
        if self.amp:
            # No weight-cast cache: a CUDA graph must recompute the casts of the updated weights.
            return torch.autocast(device_type="cuda", dtype=torch.bfloat16, cache_enabled=False)
        return contextlib.nullcontext()

    # --- collection ------------------------------------------------------------------------

    @property
    def lr(self) -> torch.Tensor:
        """The current learning rate (a 0-dim device tensor)."""
        return self.optimizer.param_groups[0]["lr"]

    def _dist(self, loc: torch.Tensor) -> IndependentNormal:
        return IndependentNormal(loc, self.ac.actor.std.expand_as(loc), validate_args=False)

    @torch.no_grad()
    def act(self, obs: torch.Tensor, priv: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Sample actions for a step: ``obs`` (N, H·D) raw history, ``priv`` (N, P) true z_p.

        Returns ``action`` (N, A), its ``log_prob`` (N,) and the critic's ``value`` (N,).
        """
        loc, value = self._policy(obs, priv)
        # Drawn outside the compiled parts: Dynamo breaks its graph at a seeded draw.
        noise = torch.randn(loc.shape, generator=self.generator, device=self.device)
        action, log_prob = self._sample(loc, noise)
        self._act_loc = loc
        return action, log_prob, value

    def _policy_eager(self, obs: torch.Tensor, priv: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """act's network pass: the action mean and the critic's value (what ``algo.compile``
        fuses for collection: the normalisers, the first layers' padding and casts, the ELUs)."""
        ac = self.ac
        with self._autocast():
            h = ac.obs_norm(obs)
            loc = ac.actor(h, ac.adaptation(h))
            value = ac.critic(h, ac.priv_norm(priv)).squeeze(-1)
        return loc, value

    def _sample_eager(self, loc: torch.Tensor, noise: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        action = loc + self.ac.actor.std * noise
        return action, self._dist(loc).log_prob(action)

    @property
    def act_loc(self) -> torch.Tensor | None:
        """The action mean the last :meth:`act` left for :meth:`store` (None once stored)."""
        return self._act_loc

    def replayed_act(self, loc: torch.Tensor) -> None:
        """A CUDA graph recorded around :meth:`act` was replayed: its ``loc`` output (the
        recording's :attr:`act_loc`) is what the next :meth:`store` records."""
        self._act_loc = loc

    @torch.no_grad()
    def value(self, obs: torch.Tensor, priv: torch.Tensor) -> torch.Tensor:
        """V(obs, priv) of shape (N,), e.g. of the final pre-reset observations (``final_value``)."""
        with self._autocast():
            return self.ac.critic(self.ac.obs_norm(obs), self.ac.priv_norm(priv)).squeeze(-1)

    def store(self, t: int, tr: Transition) -> None:
        """Record step ``t`` of the rollout; call it after :meth:`act` for the same step."""
        if self._act_loc is None:
            raise RuntimeError("PPO.store(t, ...) records the step of the preceding act(); call act() first")
        r = tr.result
        if (r.final_obs is None) != (r.final_priv is None):
            raise ValueError("PPO.store: pass final_obs and final_priv together")
        s = self.storage
        s["obs"][t].copy_(tr.obs)
        s["priv"][t].copy_(tr.priv)
        s["action"][t].copy_(tr.action)
        s["loc"][t].copy_(self._act_loc)
        s["action_log_prob"][t].copy_(tr.log_prob)
        s["state_value"][t].copy_(tr.value)
        s["reward"][t].copy_(r.reward)
        s["terminated"][t].copy_(r.terminated)
        s["truncated"][t].copy_(r.truncated)
        self._has_final[t] = r.final_obs is not None
        if r.final_obs is not None:
            if "final_obs" not in s.keys():
                # Allocated on first use: loops that do not provide final observations pay nothing.
                s["final_obs"] = torch.zeros_like(s["obs"])
                s["final_priv"] = torch.zeros_like(s["priv"])
            s["final_obs"][t].copy_(r.final_obs)
            s["final_priv"][t].copy_(r.final_priv)
        self._act_loc = None

    # --- update ----------------------------------------------------------------------------

    @torch.no_grad()
    def _bootstrap_values(self) -> torch.Tensor:
        """(T, N) values to bootstrap truncated steps from: V(final_obs) where stored, else V(s_t)."""
        s = self.storage
        boot = s["state_value"].clone()
        rows = [t for t, has in enumerate(self._has_final) if has]
        if rows:
            mask = torch.zeros_like(s["truncated"])
            mask[rows] = s["truncated"][rows]
            idx = mask.nonzero(as_tuple=True)  # the one extra sync: selects the few time-outs
            boot[idx] = self.value(s["final_obs"][idx], s["final_priv"][idx])
        return boot

    @torch.no_grad()
    def compute_advantages(self, last_value: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """GAE over the stored rollout; returns (advantage, value_target), each (T, N)."""
        s = self.storage
        return gae(
            s["reward"],
            s["state_value"],
            last_value,
            s["terminated"],
            s["truncated"],
            self._bootstrap_values(),
            float(self.hp.gamma),
            float(self.hp.lam),
        )

    def update(self, last_obs: torch.Tensor, last_priv: torch.Tensor) -> dict[str, float]:
        """GAE, then num_epochs × num_minibatches steps of clipped PPO + adaptation MSE.

        ``last_obs``/``last_priv``: the observation after the rollout's last step (bootstraps
        the last value). Returns the mean statistics over minibatches (:data:`STATS`) plus
        ``lr`` (after the update) and ``action_std`` (mean std, after the update).
        """
        cfg, ac = self.hp, self.ac
        last_value = self.value(last_obs, last_priv)
        adv, target = self.compute_advantages(last_value)
        if cfg.normalize_advantage:
            # Over every rank's rollout in data-parallel training (adv.mean(), adv.std() in one process).
            mean, std = distributed.mean_std(adv)
            adv = (adv - mean) / (std + torch.finfo(adv.dtype).eps)

        s = self.storage
        data = TensorDict(
            {
                "obs": s["obs"],
                "priv": s["priv"],
                "action": s["action"],
                "loc_old": s["loc"],
                "action_log_prob": s["action_log_prob"],
                "state_value": s["state_value"].unsqueeze(-1),
                "advantage": adv.unsqueeze(-1),
                "value_target": target.unsqueeze(-1),
            },
            batch_size=s.batch_size,
        ).reshape(-1)
        acc = self._optimise(data)

        # Merge this rollout into the normalisers (used from the next rollout on); in
        # data-parallel training the batch moments are pooled over ranks first.
        ac.obs_norm.update(s["obs"])
        ac.priv_norm.update(s["priv"])

        if distributed.active():
            # The logged losses and statistics: means over ranks (one all-reduce per update).
            distributed.all_reduce_sum_(acc)
            acc /= distributed.world_size()
        extra = torch.stack([self.lr.float(), ac.actor.std.detach().mean()])
        values = torch.cat([acc, extra]).tolist()  # the update's one host sync
        return dict(zip((*STATS, "lr", "action_std"), values, strict=True))

    def _optimise(self, data: TensorDict) -> torch.Tensor:
        """num_epochs passes of num_minibatches steps over the flat rollout; mean stats (device)."""
        cfg = self.hp
        # The behaviour std: parameters have not moved since the rollout was collected.
        std_old = self.ac.actor.std.detach().clone()
        params = self.ac.trained_parameters()
        acc = torch.zeros(len(STATS), device=self.device)
        n_batch, size = data.shape[0], self.minibatch_size
        graphed = self.use_update_graph and not distributed.active()
        for _ in range(cfg.num_epochs):
            # A fresh permutation each epoch (rsl_rl's mini_batch_generator).
            perm = torch.randperm(n_batch, generator=self.generator, device=self.device)
            for i in range(cfg.num_minibatches):
                idx = perm[i * size : (i + 1) * size]
                if graphed:
                    acc += self._graphed_step(data, idx, std_old, params)
                else:
                    acc += self._step(data[idx], std_old, params)
        return acc / (cfg.num_epochs * cfg.num_minibatches)

    def _graphed_step(self, data: TensorDict, idx: torch.Tensor, std_old, params) -> torch.Tensor:
        """:meth:`_step` replayed as a CUDA graph: the minibatch is gathered into fixed buffers
        and one launch runs forward, backward, clipping and Adam. An eager minibatch launches
        ~1000 small kernels from Python (TorchRL's loss, autograd, the optimiser), which is
        most of an update's time on a GPU. Warm-up steps run eagerly on the recording stream;
        a failed recording falls back to eager steps with a warning."""
        if self._update_graph is None:
            if self._graph_warm == 0:
                self._graph_stream = torch.cuda.Stream(self.device)
                self._mb = data[idx].clone()
                self._std_old = std_old.clone()
            current = torch.cuda.current_stream(self.device)
            self._graph_stream.wait_stream(current)
            with torch.cuda.stream(self._graph_stream):
                if self._graph_warm < GRAPH_WARMUP_STEPS:
                    self._graph_warm += 1
                    out = self._step(data[idx], std_old, params)
                    current.wait_stream(self._graph_stream)
                    return out
                graph = torch.cuda.CUDAGraph()
                try:
                    self.optimizer.zero_grad(set_to_none=True)
                    with torch.cuda.graph(graph, stream=self._graph_stream):
                        self._graph_stats = self._step(self._mb, self._std_old, params)
                except Exception as exc:
                    log.warning(
                        "recording the PPO minibatch step as a CUDA graph failed (%s); stepping eagerly", exc
                    )
                    self.use_update_graph = False
                    current.wait_stream(self._graph_stream)
                    return self._step(data[idx], std_old, params)
            current.wait_stream(self._graph_stream)
            self._update_graph = graph
            log.info("PPO minibatch step recorded as a CUDA graph (%d samples)", self.minibatch_size)
        for key, buf in self._mb.items():
            torch.index_select(data[key], 0, idx, out=buf)
        self._std_old.copy_(std_old)
        self._update_graph.replay()
        return self._graph_stats

    def _step(self, mb: TensorDict, std_old: torch.Tensor, params) -> torch.Tensor:
        """One minibatch: forward, KL-adapted lr, backward, clip, Adam. Returns its stats (device)."""
        cfg = self.hp
        loss, kl, out, adaptation_mse = self._losses(mb, std_old)

        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if distributed.active():
            # Data-parallel: gradients and the KL averaged over ranks in one flattened all-reduce,
            # so every rank clips, adapts the lr and steps identically.
            (kl,) = distributed.average_gradients(params, kl)
        if cfg.schedule == "adaptive":
            # rsl_rl adapts on the KL of this minibatch's forward pass, before its step.
            self.lr.copy_(adapt_lr(self.lr, kl, cfg))
        grad_norm = torch.nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
        self.optimizer.step()

        zero = torch.zeros((), device=self.device)
        stats = (
            out["loss_objective"],
            out["loss_critic"] / cfg.value_loss_coef,
            out["entropy"],
            kl,
            out["clip_fraction"],
            out.get("value_clip_fraction", zero),
            out["explained_variance"],
            adaptation_mse,
            grad_norm,
        )
        return torch.stack([x.detach().reshape(()).float() for x in stats])

    def _forward_losses(self, mb: TensorDict, std_old: torch.Tensor):
        """The minibatch's forward pass: (total loss, KL to the behaviour policy, TorchRL's loss
        terms, the adaptation MSE). What ``algo.compile`` hands to torch.compile."""
        cfg, ac = self.hp, self.ac
        obs_n, priv_n = ac.obs_norm(mb["obs"]), ac.priv_norm(mb["priv"])
        with self._autocast():
            z_hat = ac.adaptation(obs_n)
            # ẑ_p enters the actor detached: only the regression below trains the module.
            loc = ac.actor(obs_n, z_hat.detach())
        std = ac.actor.std
        td = TensorDict(
            {
                "obs_n": obs_n,
                "priv_n": priv_n,
                "loc": loc,
                "scale": std.expand_as(loc),
                "action": mb["action"],
                "action_log_prob": mb["action_log_prob"],
                "state_value": mb["state_value"],
                "advantage": mb["advantage"],
                "value_target": mb["value_target"],
            },
            batch_size=mb.batch_size,
        )
        with self._autocast():
            out = self.loss(td)
        adaptation_mse = F.mse_loss(z_hat, priv_n)
        loss = out["loss_objective"] + out["loss_entropy"] + out["loss_critic"]
        loss = loss + cfg.adaptation.loss_coef * adaptation_mse

        kl = gaussian_kl(mb["loc_old"], std_old, loc.detach(), std.detach()).mean()
        return loss, kl, out, adaptation_mse

    # --- deployment and checkpoints --------------------------------------------------------

    def policy_inference(self) -> PolicyInference:
        """history → action mean as a plain nn.Module (shares parameters; for export)."""
        return self.ac.policy_inference()

    def state_dict(self) -> dict:
        """Networks, normalisers, optimizer, current lr and the noise/shuffle generator."""
        return {
            "model": self.ac.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "lr": float(self.lr),
            "generator": generator_state(self.generator),
        }

    def load_state_dict(self, state: dict) -> None:
        self.ac.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        # The optimiser's state and lr are new tensors now: a recorded update graph is stale.
        self._update_graph, self._graph_warm = None, 0
        # load_state_dict replaced the lr tensor by the saved one (maybe on another device).
        for group in self.optimizer.param_groups:
            group["lr"] = self._lr_tensor(state["lr"])
        if not load_generator_state(self.generator, state["generator"], self.seed):
            # CPU and CUDA generator states are not interchangeable: a checkpoint moved between
            # devices resumes with fresh noise (still seeded), not bit-identically.
            log.warning(
                "checkpoint generator is for %s, not %s: re-seeding",
                state["generator"]["device"],
                self.device.type,
            )
        self._act_loc = None
