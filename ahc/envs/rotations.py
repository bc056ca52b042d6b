"""Quaternion helpers (w, x, y, z order, MuJoCo's), batched over the leading dimension."""

from __future__ import annotations

import torch


def rotate_inverse(quat: torch.Tensor, vec: torch.Tensor) -> torch.Tensor:
    """Express world-frame vectors ``vec`` (…, 3) in the frame of unit quaternions ``quat`` (…, 4)."""
    w, xyz = quat[..., :1], quat[..., 1:]
    t = 2.0 * torch.cross(xyz, vec, dim=-1)
    return vec - w * t + torch.cross(xyz, t, dim=-1)


def yaw(quat: torch.Tensor) -> torch.Tensor:
    """Heading angle (rad) of each quaternion."""
    w, x, y, z = quat.unbind(-1)
    return torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_quat(angle: torch.Tensor) -> torch.Tensor:
    """Quaternions of pure rotations about z by ``angle``."""
    half = 0.5 * angle
    zero = torch.zeros_like(angle)
    return torch.stack([torch.cos(half), zero, zero, torch.sin(half)], dim=-1)
