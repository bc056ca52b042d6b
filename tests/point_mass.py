"""A batched toy task for checking the learner without a simulator (tests/test_rl_ppo.py).

N point masses in the plane, each chasing its own target. The action (2) is a force, scaled by
a per-env gain hidden from the policy (a stand-in for motor strength or payload); the policy
sees a history of H observations o_t = [target − position, velocity, last action], and the
privileged vector is z_p = [gain, v_x, v_y]: the velocity is in the history and the gain is
recoverable from how the velocity answers the last action, so an adaptation module can learn
both. Reward exp(−|target − position|² / σ²) ∈ (0, 1] (positive, so ending an episode early
never pays); leaving the arena terminates, the step limit truncates. Envs reset themselves;
initial episode clocks are staggered so time-outs are spread over iterations.

The loop in :func:`collect` is the one the training loop runs (act → step → store → update).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch

from ahc.envs.task import StepResult
from ahc.rl.ppo import PPO
from ahc.rl.storage import Transition


@dataclass
class PointMassConfig:
    history: int = 3
    max_steps: int = 48  # steps before a time-out
    arena: float = 2.0  # |position| beyond which the episode terminates
    start: float = 1.0  # initial positions and targets are uniform in [-start, start]^2
    gain_range: tuple[float, float] = (0.5, 1.5)
    damping: float = 0.7  # velocity kept per step
    dt: float = 0.2
    sigma: float = 0.5  # reward width


class PointMassTask:
    """Batched env with auto-reset.

    ``step(action) -> StepResult`` (the velocity task's): the ``final_*`` pair is the
    observation the step reached, before the reset of done envs.
    """

    OBS_DIM, PRIV_DIM, ACTION_DIM = 6, 3, 2

    def __init__(self, num_envs: int, cfg: PointMassConfig | None = None, *, seed: int = 0, device="cpu"):
        self.cfg = cfg or PointMassConfig()
        self.n, self.device = num_envs, torch.device(device)
        self.gen = torch.Generator(device=self.device).manual_seed(seed)
        z = lambda *s: torch.zeros(num_envs, *s, device=self.device)  # noqa: E731
        self.pos, self.vel, self.target, self.last_action = z(2), z(2), z(2), z(2)
        self.gain = z()
        self.steps = torch.zeros(num_envs, dtype=torch.long, device=self.device)
        self.history = z(self.cfg.history, self.OBS_DIM)
        self.ep_return = z()
        # Completed-episode bookkeeping on the device (read once per iteration).
        self.done_return_sum, self.done_count = z().sum(), z().sum()
        self._reset(torch.ones(num_envs, dtype=torch.bool, device=self.device))
        self.steps = torch.randint(0, self.cfg.max_steps, (num_envs,), generator=self.gen, device=self.device)

    @property
    def obs_dim(self) -> int:
        return self.cfg.history * self.OBS_DIM

    def _rand(self, *shape, lo=-1.0, hi=1.0):
        return lo + (hi - lo) * torch.rand(self.n, *shape, generator=self.gen, device=self.device)

    def _reset(self, mask: torch.Tensor) -> None:
        c, m2 = self.cfg, mask[:, None]
        self.pos = torch.where(m2, self._rand(2, lo=-c.start, hi=c.start), self.pos)
        self.target = torch.where(m2, self._rand(2, lo=-c.start, hi=c.start), self.target)
        self.vel = torch.where(m2, 0.0, self.vel)
        self.last_action = torch.where(m2, 0.0, self.last_action)
        self.gain = torch.where(mask, self._rand(lo=c.gain_range[0], hi=c.gain_range[1]), self.gain)
        self.steps = torch.where(mask, 0, self.steps)
        self.ep_return = torch.where(mask, 0.0, self.ep_return)
        o = self._obs()
        self.history = torch.where(mask[:, None, None], o[:, None].expand_as(self.history), self.history)

    def _obs(self) -> torch.Tensor:
        return torch.cat([self.target - self.pos, self.vel, self.last_action], dim=1)

    def observe(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Current (flattened history, z_p)."""
        priv = torch.cat([self.gain[:, None], self.vel], dim=1)
        return self.history.reshape(self.n, -1), priv

    def step(self, action: torch.Tensor):
        c = self.cfg
        a = action.clamp(-1.0, 1.0)
        self.vel = c.damping * self.vel + c.dt * self.gain[:, None] * a
        self.pos = self.pos + c.dt * self.vel
        self.last_action = a
        self.steps = self.steps + 1
        dist2 = (self.target - self.pos).square().sum(1)
        reward = torch.exp(-dist2 / c.sigma**2)
        terminated = self.pos.abs().amax(1) > c.arena
        truncated = (self.steps >= c.max_steps) & ~terminated
        self.ep_return = self.ep_return + reward
        done = terminated | truncated
        self.done_return_sum = self.done_return_sum + (self.ep_return * done).sum()
        self.done_count = self.done_count + done.sum()
        self.history = torch.cat([self.history[:, 1:], self._obs()[:, None]], dim=1)
        final_obs, final_priv = self.observe()
        self._reset(done)
        obs, priv = self.observe()
        return StepResult(obs, priv, reward, terminated, truncated, final_obs, final_priv)

    def pop_episode_stats(self) -> tuple[float, int]:
        """Mean return and number of the episodes completed since the last call."""
        total, count = float(self.done_return_sum), int(self.done_count)
        self.done_return_sum.zero_(), self.done_count.zero_()
        return (total / count if count else float("nan")), count


def collect(ppo: PPO, task: PointMassTask, obs: torch.Tensor, priv: torch.Tensor, *, final: bool = True):
    """One rollout of ``ppo.num_steps`` steps into ``ppo.storage``; returns the next (obs, priv).

    ``final``: hand PPO the pre-reset observations (exact time-out bootstrap), else let it use
    rsl_rl's V(s_t) approximation.
    """
    for t in range(ppo.num_steps):
        action, log_prob, value = ppo.act(obs, priv)
        result = task.step(action)
        if not final:
            result = replace(result, final_obs=None, final_priv=None)
        ppo.store(t, Transition(obs, priv, action, log_prob, value, result))
        obs, priv = result.obs, result.priv
    return obs, priv
