"""Simulator backends behind one interface (:class:`~ahc.envs.sim.base.Simulator`)."""

from __future__ import annotations

import torch
from omegaconf import DictConfig

from ahc.envs.sim.base import SimParams, Simulator
from ahc.errors import ConfigError

__all__ = ["SimParams", "Simulator", "make_simulator"]


def make_simulator(cfg: DictConfig, num_envs: int, device: torch.device | str = "cpu") -> Simulator:
    """Build ``cfg.robot`` and the backend named by ``cfg.sim.name`` for ``num_envs`` envs.

    Backends are imported on demand: ``sim=mujoco`` never imports Warp.
    """
    from ahc.envs.robots import build_robot

    name = cfg.sim.name
    if name == "mujoco":
        from ahc.envs.sim.mujoco_cpu import MujocoCpuSim

        return MujocoCpuSim(build_robot(cfg.robot, cfg.sim), cfg.sim, num_envs, device)
    if name == "warp":
        try:
            from ahc.envs.sim.warp_gpu import WarpSim
        except ImportError as exc:
            raise ConfigError(f"sim=warp is not available: {exc}") from None
        return WarpSim(build_robot(cfg.robot, cfg.sim), cfg.sim, num_envs, device)
    raise ConfigError(f"sim.name={name!r}: must be one of mujoco, warp")
