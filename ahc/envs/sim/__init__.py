"""Simulator backends behind one interface (:class:`~ahc.envs.sim.base.Simulator`)."""

from __future__ import annotations

import torch
from omegaconf import DictConfig

from ahc.envs.actuators import actuator_cfg, build_actuator
from ahc.envs.robots import build_robot
from ahc.envs.sim.base import SimParams, Simulator
from ahc.envs.sim.mujoco_cpu import MujocoCpuSim
from ahc.errors import ConfigError

__all__ = ["SimParams", "Simulator", "build_actuated_robot", "make_simulator"]


def build_actuated_robot(cfg: DictConfig):
    """``cfg.robot`` compiled for ``cfg.actuator`` (servos or torque motors), and that actuator."""
    act_cfg = actuator_cfg(cfg)
    robot = build_robot(cfg.robot, cfg.sim, torque_actuators=str(act_cfg.name) != "ideal_pd")
    return robot, build_actuator(act_cfg, robot)


def make_simulator(cfg: DictConfig, num_envs: int, device: torch.device | str = "cpu") -> Simulator:
    """Build ``cfg.robot``, its actuator and the backend named by ``cfg.sim.name`` for ``num_envs``
    envs. The Warp backend is imported on demand: ``sim=mujoco`` never imports Warp.
    """
    name = cfg.sim.name
    if name == "mujoco":
        robot, actuator = build_actuated_robot(cfg)
        return MujocoCpuSim(robot, cfg.sim, num_envs, device, actuator)
    if name == "warp":
        try:  # MuJoCo Warp is optional and slow to import: sim=warp alone pays for it
            from ahc.envs.sim.warp_gpu import WarpSim
        except ImportError as exc:
            raise ConfigError(f"sim=warp is not available: {exc}") from None
        robot, actuator = build_actuated_robot(cfg)
        return WarpSim(robot, cfg.sim, num_envs, device, actuator)
    raise ConfigError(f"sim.name={name!r}: must be one of mujoco, warp")
