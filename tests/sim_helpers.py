"""What the simulator backends' tests share."""

import torch

from ahc.envs.sim.base import SimParams


def random_params(n: int, seed: int) -> SimParams:
    """Per-env physics spread over the randomisation ranges, payloads 0–15 kg (seeded)."""
    g = torch.Generator().manual_seed(seed)

    def u(lo, hi, *shape):
        return lo + (hi - lo) * torch.rand(*shape, generator=g)

    return SimParams(
        payload_mass=u(0.0, 15.0, n),
        payload_com=u(-0.03, 0.03, n, 3),
        friction=u(0.5, 1.5, n),
        contact_damping=u(0.8, 1.2, n),
        kp_factor=u(0.9, 1.1, n),
        kd_factor=u(0.9, 1.1, n),
        motor_strength=u(0.9, 1.1, n, 12),
    )


def robot_config(name: str = "go2"):
    """conf/robot/<name>.yaml as the config composes it: typed by its schema (ahc.envs.config)."""
    from ahc.config import compose

    return compose([f"robot={name}"], check=False).robot
