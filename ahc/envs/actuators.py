"""Actuator models: how a joint target becomes a joint torque at the physics rate (the ``actuator``
group, :mod:`ahc.envs.config`; docs/design.md §7). The CPU backend runs :class:`ActuatorState`,
the Warp backend the same law as kernels (:mod:`ahc.envs.sim.warp_actuator`)."""

from __future__ import annotations

import typing
from dataclasses import dataclass

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from ahc.envs.actuator_network import HISTORY, NetworkWeights, load_network
from ahc.envs.config import ActuatorName, IdealPdCfg
from ahc.errors import ConfigError

ACTUATORS = typing.get_args(ActuatorName)


@dataclass(frozen=True)
class Actuator:
    """One actuator model for the 12 joints, as the simulator backends apply it."""

    name: str
    lag_steps: int
    motor_offset: tuple[float, float]  # uniform range of the per-env, per-joint target offset (rad)
    kp: float  # N·m/rad (ideal_pd: robot.pd.kp)
    kd: float  # N·m·s/rad
    torque_limits: np.ndarray  # (12,) N·m
    vel_limits: np.ndarray  # (12,) rad/s, the no-load speeds of dc_motor's envelope
    network: NetworkWeights | None = None
    saturation_error: float = 0.0  # network: rad of steady error at which its bound is read
    fused: bool = False  # network on sim=warp: one kernel a physics step (the same law)

    @property
    def applies_torque(self) -> bool:
        """True when the backend computes the torque itself (torque actuators in MuJoCo)."""
        return self.name != "ideal_pd"

    @property
    def randomizes_offset(self) -> bool:
        return self.motor_offset[0] != 0.0 or self.motor_offset[1] != 0.0

    def describe(self) -> dict:
        """The model as plain values, for deploy.json and the logs."""
        out: dict = {"name": self.name, "lag_steps": self.lag_steps, "motor_offset": list(self.motor_offset),
                     "torque_limits": [float(v) for v in self.torque_limits]}  # fmt: skip
        if self.name == "network":
            assert self.network is not None  # every network actuator has its weights
            out.update(
                path=self.network.path, widths=list(self.network.widths), activation=self.network.activation
            )
        else:
            out.update(kp=self.kp, kd=self.kd)
        if self.name == "dc_motor":
            out["vel_limits"] = [float(v) for v in self.vel_limits]
        return out


def actuator_cfg(cfg: DictConfig) -> DictConfig:
    """``cfg.actuator``, or the first study's ideal PD for a run composed before the group existed."""
    node = cfg.get("actuator") if isinstance(cfg, DictConfig) else None
    return node if node is not None else OmegaConf.structured(IdealPdCfg)


def build_actuator(act_cfg: DictConfig, robot) -> Actuator:
    """The :class:`Actuator` of ``act_cfg`` (the ``actuator`` group) for a built robot (its limits, gains)."""
    name = str(act_cfg.name)
    if name not in ACTUATORS:
        raise ConfigError(f"actuator.name={name!r}: must be one of {', '.join(ACTUATORS)}")
    lo, hi = (float(v) for v in act_cfg.get("motor_offset", [0.0, 0.0]))
    common: dict[str, typing.Any] = dict(
        name=name,
        lag_steps=int(act_cfg.get("lag_steps", 0)),
        motor_offset=(lo, hi),
        torque_limits=np.asarray(robot.torque_limits, dtype=np.float64),
        vel_limits=np.asarray(robot.joint_vel_limits, dtype=np.float64),
    )
    if name == "ideal_pd":
        return Actuator(kp=float(robot.kp), kd=float(robot.kd), **common)
    if name == "dc_motor":
        return Actuator(kp=float(act_cfg.kp), kd=float(act_cfg.kd), **common)
    net = load_network(act_cfg.get("path"))
    # The widest joint range: no target inside the joint ranges is farther from its joint.
    span = float(np.max(robot.joint_range[:, 1] - robot.joint_range[:, 0]))
    fused = bool(act_cfg.get("fused", False))
    return Actuator(kp=0.0, kd=0.0, network=net, saturation_error=span, fused=fused, **common)


def default_actuator(robot) -> Actuator:
    """The first study's ideal PD servos (a simulator built without an actuator argument)."""
    return build_actuator(OmegaConf.structured(IdealPdCfg), robot)


def check_actuators(act: Actuator, robot) -> None:
    """The compiled model's MuJoCo actuators must be the kind ``act`` drives (servos or motors)."""
    import mujoco

    servos = bool((robot.model.actuator_biastype == mujoco.mjtBias.mjBIAS_AFFINE).all())
    if servos == act.applies_torque:
        kind = "torque" if act.applies_torque else "servo"
        raise ValueError(
            f"actuator={act.name} needs {kind} actuators: build_robot(..., torque_actuators={not servos})"
        )


# ---------------------------------------------------------------------------------- the laws


def activate(x: torch.Tensor, name: str) -> torch.Tensor:
    if name == "softsign":
        return x / (1.0 + x.abs())
    if name == "tanh":
        return torch.tanh(x)
    if name == "elu":
        return torch.nn.functional.elu(x)
    if name == "relu":
        return torch.relu(x)
    if name == "leaky_relu":
        return torch.nn.functional.leaky_relu(x, 0.01)
    raise ValueError(name)


def network_forward(net: NetworkWeights, x: torch.Tensor) -> torch.Tensor:
    """(rows, 6) → (rows,) torques, in ``x``'s dtype."""
    h = x
    for i, (w, b) in enumerate(net.layers):
        h = h @ torch.as_tensor(w, dtype=x.dtype, device=x.device).T + torch.as_tensor(
            b, dtype=x.dtype, device=x.device
        )
        if i < len(net.layers) - 1:
            h = activate(h, net.activation)
    return h[:, 0]


def envelope(dof_vel: torch.Tensor, limits: torch.Tensor, vel_limits: torch.Tensor):
    """dc_motor's (lo, hi) torque bounds at joint speeds ``dof_vel`` (…, 12)."""
    ratio = dof_vel / vel_limits
    hi = torch.minimum(torch.maximum(limits * (1.0 - ratio), -limits), limits)
    lo = torch.minimum(torch.maximum(limits * (-1.0 - ratio), -limits), limits)
    return lo, hi


def torque_bounds(act: Actuator, dof_vel: torch.Tensor, strength: torch.Tensor):
    """(lo, hi), each (N, 12): the torques the actuator can reach at joint speeds ``dof_vel``.

    ``network``: its output for a steady error of ±``saturation_error`` at a steady speed, × the
    motor strength, within the torque limits (it treats every joint alike)."""
    limits = torch.as_tensor(act.torque_limits, dtype=dof_vel.dtype, device=dof_vel.device).expand_as(dof_vel)
    if act.name == "dc_motor":
        vmax = torch.as_tensor(act.vel_limits, dtype=dof_vel.dtype, device=dof_vel.device)
        return envelope(dof_vel, limits, vmax)
    if act.name == "network":
        assert act.network is not None
        e = torch.full_like(dof_vel, act.saturation_error).reshape(-1, 1).expand(-1, HISTORY)
        v = dof_vel.reshape(-1, 1).expand(-1, HISTORY)
        s = strength.expand_as(dof_vel).to(dof_vel.dtype)
        hi = network_forward(act.network, torch.cat([-e, v], 1)).reshape(dof_vel.shape) * s
        lo = network_forward(act.network, torch.cat([e, v], 1)).reshape(dof_vel.shape) * s
        return torch.maximum(lo, -limits), torch.minimum(hi, limits)
    return -limits, limits


class ActuatorState:
    """The lag buffer and the (q − q*, q̇) histories of N envs, and the torque law, in torch.

    Used by the CPU backend between single physics steps; the Warp backend keeps the same
    buffers as Warp arrays. Every buffer is updated in place.
    """

    def __init__(self, act: Actuator, n: int, default_q: np.ndarray, dtype=torch.float64, device="cpu"):
        self.act = act
        f = dict(dtype=dtype, device=device)
        self.default_q = torch.as_tensor(default_q, **f)
        self.lag = self.default_q.repeat(n, act.lag_steps + 1, 1)  # (N, L+1, 12), oldest first
        self.err = torch.zeros(n, HISTORY, 12, **f)  # q − (q* + o), newest first
        self.vel = torch.zeros(n, HISTORY, 12, **f)
        self.limits = torch.as_tensor(act.torque_limits, **f)
        self.vel_limits = torch.as_tensor(act.vel_limits, **f)

    def reset(self, ids, q: torch.Tensor, qd: torch.Tensor, offset: torch.Tensor) -> None:
        """Envs ``ids`` start held steady: targets at the default pose, histories at ``q``, ``qd``."""
        self.lag[ids] = self.default_q
        self.err[ids] = (q - self.default_q - offset)[:, None, :]
        self.vel[ids] = qd[:, None, :]

    def torque(self, q, qd, target, offset, strength, kp_factor, kd_factor) -> torch.Tensor:
        """One physics step: push ``target`` (N, 12) into the lag buffer; the torque (N, 12)."""
        self.lag[:, :-1] = self.lag[:, 1:].clone()
        self.lag[:, -1] = target
        tgt = self.lag[:, 0] + offset
        self.err[:, 1:] = self.err[:, :-1].clone()
        self.vel[:, 1:] = self.vel[:, :-1].clone()
        self.err[:, 0] = q - tgt
        self.vel[:, 0] = qd
        a = self.act
        if a.name == "network":
            assert a.network is not None
            x = torch.cat([self.err, self.vel], dim=1).transpose(1, 2).reshape(-1, 2 * HISTORY)
            tau = network_forward(a.network, x).reshape(q.shape) * strength
            return torch.clamp(tau, -self.limits, self.limits)
        tau = strength * (a.kp * kp_factor[:, None] * (tgt - q) - a.kd * kd_factor[:, None] * qd)
        lo, hi = envelope(qd, self.limits, self.vel_limits)
        return torch.minimum(torch.maximum(tau, lo), hi)

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {"lag": self.lag.clone(), "err": self.err.clone(), "vel": self.vel.clone()}

    def load_state_dict(self, state: dict) -> None:
        for key in ("lag", "err", "vel"):
            if key not in state or tuple(state[key].shape) != tuple(getattr(self, key).shape):
                raise ValueError(
                    f"actuator state: {key} missing or of another shape (another actuator.lag_steps?)"
                )
            getattr(self, key).copy_(state[key])
