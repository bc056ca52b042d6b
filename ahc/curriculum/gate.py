"""The success gate (paper §III-C, Eqs 11–12): per-step signals and the segment verdict.

A matchup is one command segment of one env. Per step the environment computes Eqs 11–12 with
:meth:`SuccessGate.rewards` and adds the step's :data:`SIGNALS` with
:meth:`SuccessGate.accumulate`; at the segment's end (command resample, timeout or fall)
:meth:`SuccessGate.finish` turns the segment means into a win or a loss and resets those envs'
sums.

Two success tests (``success.rule``):

- ``ahc`` (paper Eqs 11–12): win ⇔ not fell ∧ r̄_vx ≥ γ_v ∧ r̄_ωz ≥ γ_ω, means over the
  segment's steps.
- ``wtw`` (Walk-These-Ways' ``RewardThresholdCurriculum`` test): win ⇔ not fell ∧ each of its
  four reward kernels (xy-velocity and yaw tracking, the two contact-schedule terms) summed over
  the segment and divided by the *nominal* segment length exceeds its threshold (a segment cut
  short counts its missing steps as zero, as WTW's ``command_sums / ep_len`` does).

With ``in_success`` on, either test also needs r̄_en ≥ γ_en (Eq 12); off, r_en is only logged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

# Column order of the (n, 3) Eq 11–12 rewards, and the first three of the accumulated signals.
R_VX, R_WZ, R_EN = 0, 1, 2
# Every per-step signal a segment accumulates: Eqs 11–12, the Eq 13 power and measured |v_x|,
# |ω_z| (what Eq 12 divides by: the gate's calibration reads them), then WTW's four kernels.
SIGNALS = (
    "r_vx",
    "r_wz",
    "r_en",
    "power",
    "abs_vx",
    "abs_wz",
    "tracking_lin_vel",
    "tracking_ang_vel",
    "tracking_contacts_shaped_force",
    "tracking_contacts_shaped_vel",
)
POWER, ABS_VX, ABS_WZ = 3, 4, 5
WTW_TERMS = SIGNALS[6:]
WTW_COLUMNS = range(6, len(SIGNALS))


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
    """Eq 12 with ε added: exp(−P / ((m + m_p)(λ_x|v_x| + λ_z|ω_z| + ε) g)), measured velocities.

    ``total_mass`` is m + m_p (robot plus payload) per env or one number. ε > 0 keeps a robot
    standing still finite; the paper's Eq 12 has none (docs/design.md §2).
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
    rule: str = "ahc"
    # WTW's thresholds on its four kernels (order of WTW_TERMS) and the nominal segment length.
    wtw_thresholds: tuple[float, float, float, float] = (0.8, 0.7, 0.9, 0.9)
    segment_steps: int = 1

    @classmethod
    def from_cfg(cls, cfg) -> GateParams:
        s, g = cfg.success, cfg.gate
        control_dt = float(cfg.sim.dt) * int(cfg.sim.decimation)
        return cls(
            rule=str(s.rule),
            wtw_thresholds=tuple(float(s.wtw[k]) for k in WTW_TERMS),
            # The task's own rounding of resample_s into control steps.
            segment_steps=max(1, round(float(cfg.env.resample_s) / control_dt)),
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


def decide(means: Tensor, fell: Tensor, params: GateParams, nominal: Tensor | None = None) -> Tensor:
    """(n,) bool win of segments with means (n, K) over the columns of :data:`SIGNALS` (at least
    [r̄_vx, r̄_ωz, r̄_en] for the ``ahc`` rule); a fall is a loss, and so is a segment with no
    steps (nan means compare false). ``nominal`` (n, K): sums over the nominal segment length,
    which the ``wtw`` rule reads (WTW's strict ``>``; a term it does not compute is nan there and
    passes, as WTW skips a term whose reward scale is 0)."""
    if params.rule == "wtw":
        if nominal is None:
            raise ValueError("the wtw success rule needs the sums over the nominal segment length")
        win = ~fell & torch.isfinite(means[:, R_VX])
        for col, threshold in zip(WTW_COLUMNS, params.wtw_thresholds, strict=True):
            v = nominal[:, col]
            win = win & ((v > threshold) | torch.isnan(v))
    else:
        win = (means[:, R_VX] >= params.gamma_v) & (means[:, R_WZ] >= params.gamma_w) & ~fell
    if params.in_success:
        win = win & (means[:, R_EN] >= params.gamma_en)
    return win


class SuccessGate:
    """Eqs 11–12 per step and a per-env segment accumulator (sums and step counts).

    State: ``sums`` (num_envs, len(SIGNALS)) float64 and ``steps`` (num_envs,) long on
    ``device``; no randomness. Every method is vectorised over envs and free of host syncs.
    """

    def __init__(self, params: GateParams, num_envs: int, device: torch.device | str = "cpu"):
        self.params = params
        self.num_envs = int(num_envs)
        self.device = torch.device(device)
        self.sums = torch.zeros((self.num_envs, len(SIGNALS)), dtype=torch.float64, device=self.device)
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

    @staticmethod
    def signals(rewards: Tensor, power: Tensor, vx: Tensor, wz: Tensor, wtw: dict[str, Tensor]) -> Tensor:
        """(n, len(SIGNALS)) one step's signals: the Eq 11–12 ``rewards`` (n, 3), power, measured
        |v_x| and |ω_z|, and WTW's four unscaled kernels from ``wtw`` (the contact-schedule terms
        as 1 + term, WTW's ``scale + reward``; nan for a term not given)."""
        cols = [wtw[k] if k in wtw else torch.full_like(power, math.nan) for k in WTW_TERMS]
        cols[2:] = [1.0 + c for c in cols[2:]]
        extra = torch.stack([power, vx.abs(), wz.abs(), *cols], dim=1)
        return torch.cat([rewards.to(extra.dtype), extra], dim=1)

    def accumulate(self, signals: Tensor) -> None:
        """Add one step's (num_envs, len(SIGNALS)) signals to every env's segment."""
        if signals.shape != self.sums.shape:
            raise ValueError(f"signals {tuple(signals.shape)}: expected {tuple(self.sums.shape)}")
        self.sums += signals.to(torch.float64)
        self.steps += 1

    def step(self, vx, wz, vx_cmd, wz_cmd, power, total_mass, wtw: dict[str, Tensor] | None = None) -> Tensor:
        """:meth:`rewards` then :meth:`accumulate`; returns the rewards (the env reuses r_en)."""
        r = self.rewards(vx, wz, vx_cmd, wz_cmd, power, total_mass)
        self.accumulate(self.signals(r, power, vx, wz, wtw or {}))
        return r

    def means(self) -> Tensor:
        """(num_envs, len(SIGNALS)) segment means so far (nan for an env with no steps)."""
        steps = self.steps.to(torch.float64)[:, None]
        return torch.where(steps > 0, self.sums / steps.clamp(min=1.0), math.nan)

    def nominal_means(self) -> Tensor:
        """Sums over the nominal segment length (the ``wtw`` rule's mean), nan with no steps."""
        steps = self.steps.to(torch.float64)[:, None]
        return torch.where(steps > 0, self.sums / float(self.params.segment_steps), math.nan)

    def finish(self, env_mask: Tensor, fell: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """End the segments of the envs in ``env_mask`` (num_envs,) bool.

        Returns ``(success (num_envs,) bool, means (num_envs, len(SIGNALS)))``: the verdict and means of
        the finished envs (success is False, means are those so far, elsewhere), and resets the
        finished envs' sums and counts. ``fell`` (num_envs,) bool marks segments that ended by a
        fall, which are losses.
        """
        env_mask = env_mask.to(device=self.device, dtype=torch.bool)
        fell = torch.zeros_like(env_mask) if fell is None else fell.to(device=self.device, dtype=torch.bool)
        means = self.means()
        nominal = self.nominal_means() if self.params.rule == "wtw" else None
        success = decide(means, fell, self.params, nominal) & env_mask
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
        if tuple(state["sums"].shape) != tuple(self.sums.shape):
            raise ValueError(
                f"gate state holds {tuple(state['sums'].shape)} segment sums (envs × signals), "
                f"this gate {tuple(self.sums.shape)}"
            )
        self.sums.copy_(state["sums"])
        self.steps.copy_(state["steps"])

    def __repr__(self) -> str:
        return f"SuccessGate({self.params}, num_envs={self.num_envs}, device={self.device})"


class SegmentLog:
    """The last ``capacity`` finished segments' means, kept on the device: the data the gate is
    calibrated from (the r_en distribution of tracked matchups, Eq 12's power and speeds).

    A ring buffer written with masked scatters (no host sync, so it runs inside the captured
    step); :meth:`export` returns the rows in the order they finished.
    """

    COLUMNS = (
        "power", "abs_vx", "abs_wz", "total_mass", "cmd_vx", "cmd_wz",
        "r_vx", "r_wz", "r_en", "won", "fell", "steps",
    )  # fmt: skip

    def __init__(self, capacity: int, device: torch.device | str = "cpu"):
        self.capacity = int(capacity)
        self.device = torch.device(device)
        # One spare row: unmasked entries are written there and never read.
        self.rows = torch.zeros((self.capacity + 1, len(self.COLUMNS)), device=self.device)
        self.count = torch.zeros((), dtype=torch.long, device=self.device)

    def record(
        self, mask: Tensor, means: Tensor, total_mass, cmd: Tensor, won: Tensor, fell: Tensor, steps
    ) -> None:
        """Add the segments of the envs in ``mask`` (``means`` over :data:`SIGNALS`)."""
        if self.capacity == 0:
            return
        m = means.float()
        n = mask.shape[0]
        mass = torch.as_tensor(total_mass, dtype=torch.float32, device=self.device).expand(n)
        row = torch.stack(
            [m[:, POWER], m[:, ABS_VX], m[:, ABS_WZ], mass, cmd[:, 0], cmd[:, 2], m[:, R_VX], m[:, R_WZ],
             m[:, R_EN], won.float(), fell.float(), steps.float()],
            dim=1,
        )  # fmt: skip
        k = mask.long()
        slot = torch.remainder(self.count + torch.cumsum(k, 0) - 1, self.capacity)
        self.rows.index_copy_(0, torch.where(mask, slot, self.capacity), row)
        self.count += k.sum()

    def export(self) -> dict[str, Tensor]:
        """Host copy, oldest first: one (k,) float tensor per column, k <= capacity."""
        count = int(self.count)
        k = min(count, self.capacity)
        start = count % self.capacity if count > self.capacity else 0
        order = (torch.arange(k) + start) % max(self.capacity, 1)
        rows = self.rows[: self.capacity].cpu()[order]
        return {name: rows[:, i].clone() for i, name in enumerate(self.COLUMNS)} | {"recorded": count}

    def state_dict(self) -> dict[str, Any]:
        return {"rows": self.rows.clone(), "count": self.count.clone()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if tuple(state["rows"].shape) != tuple(self.rows.shape):
            raise ValueError(
                f"segment log holds {tuple(state['rows'].shape)} rows, this one {tuple(self.rows.shape)}"
            )
        self.rows.copy_(state["rows"])
        self.count.copy_(state["count"])
