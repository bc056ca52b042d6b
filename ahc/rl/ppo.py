"""PPO with concurrent adaptation-module training (paper §III-D, refs [48], [49]): act, store, the
minibatch update and the adaptive lr. The rollout and its advantages are :mod:`ahc.rl.storage`'s,
the loss :mod:`ahc.rl.loss`'s; what is frozen when, and where it syncs: docs/design.md §8."""

from __future__ import annotations

import contextlib
import logging
from types import SimpleNamespace
from typing import cast

import torch
import torch.nn.functional as F
from omegaconf import DictConfig, OmegaConf

from ahc import distributed
from ahc.errors import ConfigError
from ahc.generators import generator_state, load_generator_state, make_generator
from ahc.rl._torchrl import IndependentNormal, TensorDict
from ahc.rl.config import check_ppo
from ahc.rl.cuda_graph import CapturedStep
from ahc.rl.loss import make_loss
from ahc.rl.networks import ActorCritic, PolicyInference
from ahc.rl.storage import RolloutStorage, Transition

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


def _update_graph_wanted(mode, device: torch.device) -> bool:
    """``algo.cuda_graph``: auto (on CUDA), true (required: an error elsewhere) or false."""
    if mode is True and device.type != "cuda":
        raise ConfigError(f"algo.cuda_graph=true needs CUDA; the learner is on {device}: use auto or false")
    return device.type == "cuda" and mode is not False


class PPO:
    """Clipped PPO + adaptation module, on one device, for a fixed number of envs.

    The training loop steps a batched torch env itself (like rsl_rl) and drives it::

        ppo = PPO(cfg.algo, H * D, 5, 12, N, dev, seed=cfg.seed)
        for it in range(iterations):
            for t in range(ppo.num_steps):
                action, log_prob, value = ppo.act(obs, priv)
                result = env.step(action)  # a StepResult: reward, terminated, …, the next obs, priv
                ppo.store(t, Transition(obs, priv, action, log_prob, value, result))
                obs, priv = result.obs, result.priv
            stats = ppo.update(obs, priv)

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
        self._update_graph: CapturedStep | None = None  # made at the first graphed minibatch
        self.loss = make_loss(self.ac.critic, cfg, self.device)
        self._losses = torch.compile(self._forward_losses) if cfg.compile else self._forward_losses
        self._policy = torch.compile(self._policy_eager) if cfg.compile else self._policy_eager
        self._sample = torch.compile(self._sample_eager) if cfg.compile else self._sample_eager
        self.storage = RolloutStorage(
            self.num_steps, self.num_envs, obs_dim, priv_dim, action_dim, self.device
        )
        self._act_loc: torch.Tensor | None = None

    # --- construction ----------------------------------------------------------------------

    def _lr_tensor(self, value: float) -> torch.Tensor:
        # A device tensor: the KL schedule changes it in place with no host round trip, and
        # fused Adam reads it on the device.
        return torch.tensor(float(value), device=self.device)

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
        self.storage.add(t, tr, self._act_loc)
        self._act_loc = None

    # --- update ----------------------------------------------------------------------------

    def update(self, last_obs: torch.Tensor, last_priv: torch.Tensor) -> dict[str, float]:
        """GAE, then num_epochs × num_minibatches steps of clipped PPO + adaptation MSE.

        ``last_obs``/``last_priv``: the observation after the rollout's last step (bootstraps
        the last value). Returns the mean statistics over minibatches (:data:`STATS`) plus
        ``lr`` (after the update) and ``action_std`` (mean std, after the update).
        """
        cfg, ac = self.hp, self.ac
        last_value = self.value(last_obs, last_priv)
        adv, target = self.storage.advantages(last_value, self.value, float(cfg.gamma), float(cfg.lam))
        if cfg.normalize_advantage:
            # Over every rank's rollout in data-parallel training (adv.mean(), adv.std() in one process).
            mean, std = distributed.mean_std(adv)
            adv = (adv - mean) / (std + torch.finfo(adv.dtype).eps)

        data = self.storage.batch(adv, target)
        acc = self._optimise(data)

        # Merge this rollout into the normalisers (used from the next rollout on); in
        # data-parallel training the batch moments are pooled over ranks first.
        ac.obs_norm.update(self.storage.data["obs"])
        ac.priv_norm.update(self.storage.data["priv"])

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
        graph = self._update_graph
        if graph is None:
            graph = self._update_graph = CapturedStep(self.device, GRAPH_WARMUP_STEPS)
            self._mb = data[idx].clone()
            self._std_old = std_old.clone()
        if not graph.recorded:
            if graph.warming:
                return graph.warm_up(lambda: self._step(data[idx], std_old, params))
            # Gradients allocated inside the capture, from the graph's memory pool.
            self.optimizer.zero_grad(set_to_none=True)
            try:
                graph.record(lambda: self._step(self._mb, self._std_old, params))
            except Exception as exc:
                log.warning(
                    "recording the PPO minibatch step as a CUDA graph failed (%s); stepping eagerly", exc
                )
                self.use_update_graph = False
                return self._step(data[idx], std_old, params)
            log.info("PPO minibatch step recorded as a CUDA graph (%d samples)", self.minibatch_size)
        for key, buf in self._mb.items():
            # RolloutStorage.batch is flat: every value is a tensor, none a nested TensorDict.
            torch.index_select(data[key], 0, idx, out=cast(torch.Tensor, buf))
        self._std_old.copy_(std_old)
        graph.replay()
        return graph.outputs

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
        self._update_graph = None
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
