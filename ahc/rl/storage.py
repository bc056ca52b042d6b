"""The rollout storage: one iteration's transitions, preallocated on the device as a [T, N]
TensorDict, and GAE over them, with time-outs bootstrapped (docs/design.md §8)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import torch

from ahc.rl._torchrl import TensorDict, generalized_advantage_estimate

if TYPE_CHECKING:
    from ahc.envs.task import StepResult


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


# V(obs, priv) of shape (N,): the critic, as the learner evaluates it.
ValueFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


class RolloutStorage:
    """``num_steps`` × ``num_envs`` transitions on ``device``; :attr:`data` is the TensorDict.

    Its keys: ``obs`` (T, N, H·D), ``priv`` (T, N, P), ``action`` and ``loc`` (the behaviour
    mean) (T, N, A), ``action_log_prob``, ``state_value``, ``reward`` (T, N), ``terminated``,
    ``truncated`` (T, N) bool; ``final_obs``/``final_priv`` when the loop provides them. Entry t
    holds the observation the action was taken in and what the step that followed returned.
    """

    def __init__(self, num_steps: int, num_envs: int, obs_dim: int, priv_dim: int, action_dim: int, device):
        T, N, dev = num_steps, num_envs, torch.device(device)
        f32: dict[str, Any] = dict(device=dev, dtype=torch.float32)
        self.data = TensorDict(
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
        self._has_final = [False] * T

    def add(self, t: int, tr: Transition, loc: torch.Tensor) -> None:
        """Record step ``t``: the transition and ``loc``, the behaviour mean its action was drawn around."""
        r = tr.result
        if (r.final_obs is None) != (r.final_priv is None):
            raise ValueError("PPO.store: pass final_obs and final_priv together")
        s = self.data
        s["obs"][t].copy_(tr.obs)
        s["priv"][t].copy_(tr.priv)
        s["action"][t].copy_(tr.action)
        s["loc"][t].copy_(loc)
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

    @torch.no_grad()
    def bootstrap_values(self, value: ValueFn) -> torch.Tensor:
        """(T, N) values to bootstrap truncated steps from: V(final_obs) where stored, else V(s_t)."""
        s = self.data
        boot = s["state_value"].clone()
        rows = [t for t, has in enumerate(self._has_final) if has]
        if rows:
            mask = torch.zeros_like(s["truncated"])
            mask[rows] = s["truncated"][rows]
            idx = mask.nonzero(as_tuple=True)  # the one extra sync: selects the few time-outs
            boot[idx] = value(s["final_obs"][idx], s["final_priv"][idx])
        return boot

    @torch.no_grad()
    def advantages(
        self, last_value: torch.Tensor, value: ValueFn, gamma: float, lam: float
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """GAE over the stored rollout; returns (advantage, value_target), each (T, N)."""
        s = self.data
        return gae(
            s["reward"],
            s["state_value"],
            last_value,
            s["terminated"],
            s["truncated"],
            self.bootstrap_values(value),
            gamma,
            lam,
        )

    def batch(self, advantage: torch.Tensor, value_target: torch.Tensor) -> TensorDict:
        """The rollout flattened to T·N samples, with its advantages and targets, for the minibatches."""
        s = self.data
        return TensorDict(
            {
                "obs": s["obs"],
                "priv": s["priv"],
                "action": s["action"],
                "loc_old": s["loc"],
                "action_log_prob": s["action_log_prob"],
                "state_value": s["state_value"].unsqueeze(-1),
                "advantage": advantage.unsqueeze(-1),
                "value_target": value_target.unsqueeze(-1),
            },
            batch_size=s.batch_size,
        ).reshape(-1)
