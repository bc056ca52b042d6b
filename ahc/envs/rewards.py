"""Reward terms: Walk-These-Ways' terms (ref [32]) plus the energy reward r_en (Eq 12).

Every term maps a step's :class:`RewardInputs` and the run's :class:`RewardConstants` to a (N,)
tensor; the config's scale (times the control dt, as in legged_gym) weights it. Penalties return
a non-negative quantity and carry a negative scale; WTW's contact-schedule terms return
non-positive values under a positive scale, as WTW.
"""

from __future__ import annotations

import typing
from collections.abc import Callable
from dataclasses import dataclass

import torch

from ahc.envs.rotations import rotate_inverse, yaw, yaw_quat
from ahc.errors import ConfigError


@dataclass
class RewardInputs:
    """What the reward terms read that changes every control step."""

    cmd: torch.Tensor  # (N, 3) v_x, v_y, ω_z command
    behaviour: torch.Tensor  # (N, 7) b: height, frequency, pitch, roll, swing h, stance l, stance w
    base_pos: torch.Tensor  # (N, 3) world
    base_quat: torch.Tensor  # (N, 4)
    lin_vel: torch.Tensor  # (N, 3) base frame
    ang_vel: torch.Tensor  # (N, 3) base frame
    gravity: torch.Tensor  # (N, 3) projected gravity, base frame
    dof_pos: torch.Tensor  # (N, 12)
    dof_vel: torch.Tensor  # (N, 12)
    last_dof_vel: torch.Tensor  # (N, 12)
    torque: torch.Tensor  # (N, 12)
    action: torch.Tensor  # (N, 12)
    last_action: torch.Tensor  # (N, 12)
    last_last_action: torch.Tensor  # (N, 12)
    foot_pos: torch.Tensor  # (N, 4, 3) world
    foot_vel: torch.Tensor  # (N, 4, 3) world
    foot_force: torch.Tensor  # (N, 4)
    leg_force: torch.Tensor  # (N, 8)
    foot_phase: torch.Tensor  # (N, 4)
    desired_contact: torch.Tensor  # (N, 4)
    r_en: torch.Tensor  # (N,) Eq 12 per step


@dataclass(frozen=True)
class RewardConstants:
    """What the terms read that is fixed for a run (config and robot): bound once, at construction."""

    dt: float  # control step (s)
    tracking_sigma: float
    gait_force_sigma: float
    gait_vel_sigma: float
    base_height_target: float
    contact_force: float
    collision_force: float
    foot_radius: float
    dof_lower: torch.Tensor  # (12,) soft limits
    dof_upper: torch.Tensor  # (12,)
    front_sign: torch.Tensor  # (4,) +1 for front feet, -1 for hind (FL, FR, RL, RR)
    left_sign: torch.Tensor  # (4,) +1 for left feet, -1 for right


def tracking_lin_vel(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    err = torch.sum(torch.square(x.cmd[:, :2] - x.lin_vel[:, :2]), dim=1)
    return torch.exp(-err / c.tracking_sigma)


def tracking_ang_vel(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    return torch.exp(-torch.square(x.cmd[:, 2] - x.ang_vel[:, 2]) / c.tracking_sigma)


def lin_vel_z(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    return torch.square(x.lin_vel[:, 2])


def ang_vel_xy(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    return torch.sum(torch.square(x.ang_vel[:, :2]), dim=1)


def _axis_quat(angle: torch.Tensor, axis: int) -> torch.Tensor:
    q = torch.zeros(angle.shape + (4,), device=angle.device, dtype=angle.dtype)
    q[..., 0] = torch.cos(0.5 * angle)
    q[..., 1 + axis] = torch.sin(0.5 * angle)
    return q


def _quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        dim=-1,
    )


def orientation_control(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    """Projected gravity against the one the commanded pitch and roll give (WTW)."""
    pitch, roll = x.behaviour[:, 2], x.behaviour[:, 3]
    desired = _quat_mul(_axis_quat(-roll, 0), _axis_quat(-pitch, 1))
    down = torch.zeros_like(desired[:, 1:])
    down[:, 2] = -1.0
    g_des = rotate_inverse(desired, down)
    return torch.sum(torch.square(x.gravity[:, :2] - g_des[:, :2]), dim=1)


def torques(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    return torch.sum(torch.square(x.torque), dim=1)


def dof_vel(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    return torch.sum(torch.square(x.dof_vel), dim=1)


def dof_acc(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    return torch.sum(torch.square((x.last_dof_vel - x.dof_vel) / c.dt), dim=1)


def collision(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    return torch.sum((x.leg_force > c.collision_force).float(), dim=1)


def action_rate(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    return torch.sum(torch.square(x.action - x.last_action), dim=1)


def action_smoothness_2(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    return torch.sum(torch.square(x.action - 2.0 * x.last_action + x.last_last_action), dim=1)


def tracking_contacts_shaped_force(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    """Penalise foot force during scheduled swing (WTW; ≤ 0, positive scale)."""
    swing = 1.0 - x.desired_contact
    return -torch.mean(swing * (1.0 - torch.exp(-torch.square(x.foot_force) / c.gait_force_sigma)), dim=1)


def tracking_contacts_shaped_vel(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    """Penalise foot speed during scheduled stance (WTW; ≤ 0, positive scale)."""
    speed2 = torch.sum(torch.square(x.foot_vel), dim=2)
    return -torch.mean(x.desired_contact * (1.0 - torch.exp(-speed2 / c.gait_vel_sigma)), dim=1)


def base_height(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    target = c.base_height_target + x.behaviour[:, 0]
    return torch.square(x.base_pos[:, 2] - target)


def feet_slip(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    contact = (x.foot_force > c.contact_force).float()
    return torch.sum(contact * torch.sum(torch.square(x.foot_vel[:, :, :2]), dim=2), dim=1)


def dof_pos_limits(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    out = (c.dof_lower - x.dof_pos).clamp(min=0.0) + (x.dof_pos - c.dof_upper).clamp(min=0.0)
    return torch.sum(out, dim=1)


def raibert_heuristic(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    """Foot placement against the Raibert heuristic for the commanded stance (WTW)."""
    rel = x.foot_pos - x.base_pos[:, None, :]
    heading = yaw_quat(yaw(x.base_quat))[:, None, :].expand(-1, 4, -1)
    feet = rotate_inverse(heading, rel)
    length, width, freq = x.behaviour[:, 5:6], x.behaviour[:, 6:7], x.behaviour[:, 1:2]
    sign_x, sign_y = c.front_sign, c.left_sign
    phases = torch.abs(1.0 - 2.0 * x.foot_phase) - 0.5
    y_vel = x.cmd[:, 2:3] * length / 2.0
    x_off = phases * x.cmd[:, 0:1] * (0.5 / freq)
    # Yaw turns the front and hind pairs' lateral offsets in opposite directions.
    y_off = phases * y_vel * (0.5 / freq) * sign_x
    des_x = sign_x * length / 2.0 + x_off
    des_y = sign_y * width / 2.0 + y_off
    return torch.sum(torch.square(des_x - feet[:, :, 0]) + torch.square(des_y - feet[:, :, 1]), dim=1)


def feet_clearance(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    """Swing-foot height against the commanded swing height along the swing (WTW)."""
    phases = 1.0 - torch.abs(1.0 - torch.clip(2.0 * x.foot_phase - 1.0, 0.0, 1.0) * 2.0)
    target = x.behaviour[:, 4:5] * phases + c.foot_radius
    err = torch.square(target - x.foot_pos[:, :, 2]) * (1.0 - x.desired_contact)
    return torch.sum(err, dim=1)


def energy(x: RewardInputs, c: RewardConstants) -> torch.Tensor:
    """r_en of Eq 12, the CoT-like energy reward (weight from the gate config)."""
    return x.r_en


TERMS: dict[str, Callable[[RewardInputs, RewardConstants], torch.Tensor]] = {
    fn.__name__: fn
    for fn in (
        tracking_lin_vel,
        tracking_ang_vel,
        lin_vel_z,
        ang_vel_xy,
        orientation_control,
        torques,
        dof_vel,
        dof_acc,
        collision,
        action_rate,
        action_smoothness_2,
        tracking_contacts_shaped_force,
        tracking_contacts_shaped_vel,
        base_height,
        feet_slip,
        dof_pos_limits,
        raibert_heuristic,
        feet_clearance,
        energy,
    )
}


# Terms whose values are <= 0 (they carry a positive scale, as in WTW).
NON_POSITIVE_TERMS = frozenset({"tracking_contacts_shaped_force", "tracking_contacts_shaped_vel"})
Combination = typing.Literal["ji22", "clip", "sum"]
COMBINATIONS = typing.get_args(Combination)


class RewardFunction:
    """Weighted terms combined as WTW does (``ji22``), clipped at zero (``clip``), or summed.

    ``ji22`` (Ji et al. 2022, WTW's default): r = r_pos · exp(r_neg / σ_neg), where r_neg
    collects every term whose weighted value is ≤ 0 (penalties, and WTW's contact-schedule
    terms) and r_pos the rest, so r ≥ 0 and ending an episode early never pays. WTW decides the
    split from each term's batch sum; the sign is fixed by each term's definition, so it is
    decided here once, without a host sync per step.
    """

    def __init__(
        self,
        scales: dict[str, float],
        constants: RewardConstants,
        *,
        combine: str,
        sigma_neg: float,
    ):
        unknown = set(scales) - set(TERMS)
        if unknown:
            raise ConfigError(f"env.rewards.scales: unknown term(s) {', '.join(sorted(unknown))}")
        if combine not in COMBINATIONS:
            raise ConfigError(f"env.rewards.combine={combine!r}: must be one of {', '.join(COMBINATIONS)}")
        self.constants = constants
        self.scales = {k: float(v) * constants.dt for k, v in scales.items() if float(v) != 0.0}
        self.negative = {k for k, s in self.scales.items() if (s < 0) != (k in NON_POSITIVE_TERMS)}
        self.combine, self.sigma_neg = combine, sigma_neg

    def __call__(
        self, x: RewardInputs
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor], dict[str, torch.Tensor]]:
        """(total, weighted terms, unweighted terms): the last for the WTW success test."""
        pos = torch.zeros_like(x.cmd[:, 0])
        neg = torch.zeros_like(pos)
        terms, raw = {}, {}
        for name, scale in self.scales.items():
            raw[name] = TERMS[name](x, self.constants)
            value = raw[name] * scale
            terms[name] = value
            if name in self.negative:
                neg = neg + value
            else:
                pos = pos + value
        if self.combine == "ji22":
            total = pos * torch.exp(neg / self.sigma_neg)
        elif self.combine == "clip":
            total = (pos + neg).clamp(min=0.0)
        else:
            total = pos + neg
        return total, terms, raw
