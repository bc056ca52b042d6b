"""The success gate (paper §III-C, Eqs 11–12): per-step rewards and the segment verdict.

A matchup is one command segment of one env. Per step the environment calls
:meth:`SuccessGate.step` with measured and commanded velocities, positive joint power and
total mass; at the segment's end (command resample, timeout or fall) :meth:`SuccessGate.finish`
turns the segment means into a win or a loss and resets those envs' sums.

Truth table (``in_success`` on): win ⇔ not fell ∧ r̄_vx ≥ γ_v ∧ r̄_ωz ≥ γ_ω ∧ r̄_en ≥ γ_en;
with ``in_success`` off the r_en term is dropped (r_en is still accumulated, for logging).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

# Column order of the (n, 3) reward/mean tensors.
R_VX, R_WZ, R_EN = 0, 1, 2


def tracking_reward(measured: Tensor, commanded: Tensor, sigma: float) -> Tensor:
    """Eq 11: exp(−|v − v^cmd| / σ)."""
    return torch.exp(-(measured - commanded).abs() / sigma)


def positive_power(torque: Tensor, joint_velocity: Tensor) -> Tensor:
    """Eq 13 / Eq 12's numerator: Σ_i max(τ_i q̇_i, 0) over the last (joint) axis, in W."""
    return (torque * joint_velocity).clamp(min=0.0).sum(-1)


def energy_reward(
    power: Tensor,
    total_mass: Tensor | float,
    vx: Tensor,
    wz: Tensor,
    *,
    lambda_x: float,
    lambda_z: float,
    epsilon: float,
    gravity: float,
) -> Tensor:
    """Eq 12 with SPEC's ε: exp(−P / ((m + m_p)(λ_x|v_x| + λ_z|ω_z| + ε) g)), measured velocities.

    ``total_mass`` is m + m_p (robot plus payload) per env or one number.
    """
    denom = total_mass * (lambda_x * vx.abs() + lambda_z * wz.abs() + epsilon) * gravity
    return torch.exp(-power / denom)


@dataclass(frozen=True)
class GateParams:
    """Constants of Eqs 11–12 and the thresholds (``cfg.success`` and ``cfg.gate``)."""

    sigma_x: float
    sigma_z: float
    gamma_v: float
    gamma_w: float
    gamma_en: float
    in_success: bool
    lambda_x: float
    lambda_z: float
    epsilon: float
    gravity: float

    @classmethod
    def from_cfg(cls, cfg) -> GateParams:
        s, g = cfg.success, cfg.gate
        return cls(
            sigma_x=float(s.sigma_x),
            sigma_z=float(s.sigma_z),
            gamma_v=float(s.gamma_v),
            gamma_w=float(s.gamma_w),
            gamma_en=float(g.gamma_en),
            in_success=bool(g.in_success),
            lambda_x=float(g.lambda_x),
            lambda_z=float(g.lambda_z),
            epsilon=float(g.epsilon),
            gravity=float(g.gravity),
        )


def decide(means: Tensor, fell: Tensor, params: GateParams) -> Tensor:
    """(n,) bool win of segments with means (n, 3) [r̄_vx, r̄_ωz, r̄_en]; a fall is a loss, and so
    is a segment with no steps (nan means compare false)."""
    win = (means[:, R_VX] >= params.gamma_v) & (means[:, R_WZ] >= params.gamma_w) & ~fell
    if params.in_success:
        win = win & (means[:, R_EN] >= params.gamma_en)
    return win


class SuccessGate:
    """Eqs 11–12 per step and a per-env segment accumulator (sums and step counts).

    State: ``sums`` (num_envs, 3) float64 and ``steps`` (num_envs,) long on ``device``; no
    randomness. Every method is vectorised over envs and free of host syncs.
    """

    def __init__(self, params: GateParams, num_envs: int, device: torch.device | str = "cpu"):
        self.params = params
        self.num_envs = int(num_envs)
        self.device = torch.device(device)
        self.sums = torch.zeros((self.num_envs, 3), dtype=torch.float64, device=self.device)
        self.steps = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)

    def rewards(
        self,
        vx: Tensor,
        wz: Tensor,
        vx_cmd: Tensor,
        wz_cmd: Tensor,
        power: Tensor,
        total_mass: Tensor | float,
    ) -> Tensor:
        """(n, 3) per-step [r_vx, r_ωz, r_en] (Eqs 11–12); measured v_x, ω_z in the body frame."""
        p = self.params
        return torch.stack(
            [
                tracking_reward(vx, vx_cmd, p.sigma_x),
                tracking_reward(wz, wz_cmd, p.sigma_z),
                energy_reward(
                    power,
                    total_mass,
                    vx,
                    wz,
                    lambda_x=p.lambda_x,
                    lambda_z=p.lambda_z,
                    epsilon=p.epsilon,
                    gravity=p.gravity,
                ),
            ],
            dim=1,
        )

    def accumulate(self, rewards: Tensor) -> None:
        """Add one step's (num_envs, 3) rewards to every env's segment."""
        if rewards.shape != (self.num_envs, 3):
            raise ValueError(f"rewards {tuple(rewards.shape)}: expected ({self.num_envs}, 3)")
        self.sums += rewards.to(torch.float64)
        self.steps += 1

    def step(self, vx, wz, vx_cmd, wz_cmd, power, total_mass) -> Tensor:
        """:meth:`rewards` then :meth:`accumulate`; returns the rewards (the env reuses r_en)."""
        r = self.rewards(vx, wz, vx_cmd, wz_cmd, power, total_mass)
        self.accumulate(r)
        return r

    def means(self) -> Tensor:
        """(num_envs, 3) segment means so far (nan for an env with no steps)."""
        steps = self.steps.to(torch.float64)[:, None]
        return torch.where(steps > 0, self.sums / steps.clamp(min=1.0), math.nan)

    def finish(self, env_mask: Tensor, fell: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """End the segments of the envs in ``env_mask`` (num_envs,) bool.

        Returns ``(success (num_envs,) bool, means (num_envs, 3))``: the verdict and means of
        the finished envs (success is False, means are those so far, elsewhere), and resets the
        finished envs' sums and counts. ``fell`` (num_envs,) bool marks segments that ended by a
        fall, which are losses.
        """
        env_mask = env_mask.to(device=self.device, dtype=torch.bool)
        fell = torch.zeros_like(env_mask) if fell is None else fell.to(device=self.device, dtype=torch.bool)
        means = self.means()
        success = decide(means, fell, self.params) & env_mask
        self.reset(env_mask)
        return success, means

    def reset(self, env_mask: Tensor) -> None:
        """Drop the current segments of the envs in ``env_mask`` without a verdict."""
        keep = ~env_mask.to(device=self.device, dtype=torch.bool)
        self.sums *= keep[:, None]
        self.steps *= keep

    def state_dict(self) -> dict[str, Any]:
        return {"sums": self.sums.clone(), "steps": self.steps.clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if tuple(state["sums"].shape) != (self.num_envs, 3):
            raise ValueError(
                f"gate state is for {state['sums'].shape[0]} envs, this gate has {self.num_envs}"
            )
        self.sums.copy_(state["sums"])
        self.steps.copy_(state["steps"])

    def __repr__(self) -> str:
        return f"SuccessGate({self.params}, num_envs={self.num_envs}, device={self.device})"
