"""The rollouts behind every evaluation: :class:`Evaluator` and the :class:`Recording` it returns.

A protocol (:mod:`ahc.eval.protocols`) asks :meth:`Evaluator.rollout` for one batch of envs,
N = conditions × trials, each with its payload and its v_x^cmd schedule; the rollout steps them
all in parallel with the deterministic policy (the action mean) and returns the recorded time
series, from which the protocol computes its metrics (:mod:`ahc.eval.metrics`). ``ahc eval``
(:mod:`ahc.eval.runner`), ``ahc play`` and the video build their envs here, at the physics
:func:`eval_physics` sets.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from omegaconf import DictConfig, OmegaConf

from ahc.curriculum.factory import build_curricula
from ahc.envs.observations import PRIVILEGED_KEYS
from ahc.eval.config import resolve_trials
from ahc.eval.policy import Policy

if TYPE_CHECKING:
    from ahc.progress import Progress

# Progress bar refreshes per rollout (each counts falls: one host sync on a GPU).
PROGRESS_UPDATES = 100


@dataclass
class Recording:
    """What one batched rollout recorded, per control step t (after it) and env n."""

    vx: torch.Tensor  # (T, N) measured base-frame forward velocity (m/s), before any reset
    vy: torch.Tensor  # (T, N) measured base-frame lateral velocity (m/s)
    cmd_vx: torch.Tensor  # (T, N) v_x^cmd in force during step t
    power: torch.Tensor  # (T, N) Eq 13 (W), the simulator's substep average
    fell_at: torch.Tensor  # (N,) step of the first fall or blow-up; T if none
    mass: torch.Tensor  # (N,) robot + payload (kg)
    dt: float  # control period (s)
    gravity: float  # |g| of the simulated world (m/s²)
    # (N,) step at which a joint had been at its torque limit for more than
    # eval.torque_limit.max_fraction of a window, before any fall; T if never (TorqueWatch).
    torque_at: torch.Tensor | None = None
    # (N,) the largest fraction of a window one joint spent at its limit before any fall.
    torque_frac: torch.Tensor | None = None

    def __post_init__(self):
        n = self.fell_at.shape[0]
        if self.torque_at is None:  # a recording made without a torque watch: never limited
            self.torque_at = torch.full((n,), self.steps, dtype=torch.long, device=self.fell_at.device)
        if self.torque_frac is None:
            self.torque_frac = torch.zeros(n, device=self.fell_at.device)

    @property
    def steps(self) -> int:
        return self.vx.shape[0]

    @property
    def fell(self) -> torch.Tensor:
        return self.fell_at < self.steps

    @property
    def torque_limited(self) -> torch.Tensor:
        """(N,) bool: stopped by the torque-limit rule before any fall."""
        assert self.torque_at is not None  # __post_init__ fills it
        return self.torque_at < self.steps


class TorqueWatch:
    """Per env, how long each joint has sat at its torque limit over the last ``window`` steps.

    A joint is at its limit when its torque is within ``tolerance`` × its torque limit of a bound
    of :meth:`Simulator.torque_bounds` at its speed. ``update`` once per control step, after the
    step: ``alive`` (N,) marks the envs that have not fallen yet, the only ones it counts.
    """

    def __init__(self, sim, steps: int, window: int, max_fraction: float, tolerance: float):
        n, dev = sim.num_envs, sim.device
        self.sim, self.window, self.max_fraction, self.T = (
            sim,
            max(1, int(window)),
            float(max_fraction),
            steps,
        )
        limits = torch.as_tensor(sim.robot.torque_limits, dtype=torch.float32, device=dev)
        self.slack = float(tolerance) * limits  # (12,)
        self.ring = torch.zeros(self.window, n, limits.numel(), dtype=torch.int32, device=dev)
        self.count = torch.zeros(n, limits.numel(), dtype=torch.int32, device=dev)
        self.at = torch.full((n,), steps, dtype=torch.long, device=dev)
        self.frac = torch.zeros(n, device=dev)

    def update(self, t: int, alive: torch.Tensor) -> None:
        sim = self.sim
        tau = sim.torque
        lo, hi = sim.torque_bounds(sim.qvel[:, -tau.shape[1] :])
        limited = ((tau >= hi - self.slack) | (tau <= lo + self.slack)) & alive[:, None]
        slot = t % self.window
        self.count += limited.int() - self.ring[slot]
        self.ring[slot] = limited.int()
        # The window counts from the start: steps before the first are not at the limit.
        frac = self.count.amax(1).float() / self.window
        frac = torch.where(alive, frac, torch.zeros_like(frac))
        self.frac = torch.maximum(self.frac, frac)
        first = alive & (frac > self.max_fraction) & (self.at == self.T)
        self.at = torch.where(first, t, self.at)


def eval_physics(cfg: DictConfig) -> DictConfig:
    """A copy of ``cfg`` whose ``env`` randomises only what ``eval.*`` keeps (the eval group).

    Off means the nominal value the task uses without randomisation: mid-range friction and
    contact damping, gain and strength factors 1, no CoM offset, no pushes, no initial noise.
    """
    cfg = copy.deepcopy(cfg)
    OmegaConf.set_struct(cfg, False)
    ev, env = cfg.eval, cfg.env
    rnd = env.randomize
    # Episodes neither time out nor resample during a protocol (the rollout sets the lengths);
    # a random first-episode offset would only shorten them.
    env.random_initial_episode_time = False
    # Every protocol condition builds its own task and simulator, so torch.compile would compile
    # each anew (and past Dynamo's cache limit fall back to eager) for a few seconds of stepping.
    env.compile = False
    if "compile" in cfg.sim:  # sim=warp's switch; sim=mujoco has none
        cfg.sim.compile = False
    if not ev.domain_randomization:
        for key in ("friction", "contact_damping"):
            mid = sum(float(v) for v in rnd[key]) / 2
            rnd[key] = [mid, mid]
        for key in ("kp_factor", "kd_factor", "motor_strength"):
            rnd[key] = [1.0, 1.0]
        rnd.payload_com = [0.0 for _ in rnd.payload_com]
        if "actuator" in cfg:  # the motors' calibration offsets (actuator=network, dc_motor)
            cfg.actuator.motor_offset = [0.0, 0.0]
    if not ev.pushes:
        rnd.push_max_vel = 0.0
    if not ev.init_noise:
        rnd.init_joint_noise = 0.0
        rnd.init_base_vel = 0.0
        rnd.init_random_yaw = False
    if not ev.observation_noise:
        env.observation.noise.level = 0.0
    return cfg


class Evaluator:
    """Builds batched envs at evaluation settings and rolls the policy out in them."""

    def __init__(self, cfg: DictConfig, policy: Policy, device: torch.device | str):
        self.cfg = eval_physics(cfg)
        self.policy = policy
        self.device = torch.device(device)
        self.seed = int(cfg.eval.seed)
        self.dt = float(cfg.sim.dt) * int(cfg.sim.decimation)
        self.torque_limit = cfg.eval.torque_limit
        # The speed a max_speed trial must reach to have carried its payload, for its CSV's
        # failure column (report.moving_speed, ahc.eval.failures).
        self.moving_speed = float(cfg.report.moving_speed)
        # set by evaluate(); None: no progress display
        self.progress_factory: Callable[[int, str], Progress] | None = None

    def trials(self, pcfg: DictConfig) -> int:
        return resolve_trials(pcfg.trials, self.cfg, self.device.type)

    def steps(self, seconds: float) -> int:
        return max(0, round(float(seconds) / self.dt))

    def build(self, payload_kg: torch.Tensor, vx_cmd: torch.Tensor, steps: int):
        """(sim, task) with one env per entry of ``payload_kg`` / ``vx_cmd`` (N,), reset."""
        # Here: they import mujoco, which reads MUJOCO_GL once (set first by eval.video.configure_gl).
        from ahc.envs.sim import make_simulator
        from ahc.envs.task import VelocityTask

        n = int(payload_kg.numel())
        sim = make_simulator(self.cfg, n, self.device)
        velocity, payload, gate = build_curricula(self.cfg, num_envs=n, device=self.device)
        task = VelocityTask(self.cfg, sim, velocity, payload, gate, seed=self.seed)
        # No time-out and no command resampling inside a protocol.
        task.max_episode_steps = task.resample_steps = steps + 1
        zeros = torch.zeros(n, device=self.device)
        task.fixed_command = torch.stack([vx_cmd.to(self.device, torch.float32), zeros, zeros], 1)
        task.fixed_payload = payload_kg.to(self.device, torch.float32)
        task.fixed_behaviour = task.behaviour_nominal
        return sim, task

    @torch.no_grad()
    def rollout(
        self,
        payload_kg: torch.Tensor,
        cmd_vx: torch.Tensor,
        *,
        label: str,
        lead: float | None = None,
        lead_window_s: float = 1.0,
    ) -> Recording:
        """Step N envs for T steps; ``cmd_vx`` (T, N) is v_x^cmd during each step (v_y = ω_z = 0).

        ``lead`` (m/s): the command is held to at most the measured v_x (an exponential mean
        over ``lead_window_s``) plus ``lead``, as an operator stops pushing the stick when the
        robot stops speeding up; the recording holds the commands given.
        """
        T, n = cmd_vx.shape
        dev = self.device
        cmd_vx = cmd_vx.to(dev, torch.float32)
        sim, task = self.build(payload_kg, cmd_vx[0], T)
        try:
            ivx, ivy = PRIVILEGED_KEYS.index("v_x"), PRIVILEGED_KEYS.index("v_y")
            obs, _ = task.reset()
            rec = Recording(
                vx=torch.zeros(T, n, device=dev),
                vy=torch.zeros(T, n, device=dev),
                cmd_vx=cmd_vx,
                power=torch.zeros(T, n, device=dev),
                fell_at=torch.full((n,), T, dtype=torch.long, device=dev),
                mass=sim.total_mass.clone(),
                dt=self.dt,
                gravity=float(torch.linalg.vector_norm(torch.as_tensor(sim.robot.model.opt.gravity))),
            )
            zeros = torch.zeros(n, device=dev)
            tl = self.torque_limit
            watch = TorqueWatch(sim, T, self.steps(tl.window_s), tl.max_fraction, tl.tolerance)
            refresh = max(1, T // PROGRESS_UPDATES)
            if lead is not None:
                rec.cmd_vx = cmd_vx.clone()
                followed = torch.zeros(n, device=dev)
                alpha = min(1.0, self.dt / max(lead_window_s, self.dt))
            with self._progress(T, label) as bar:
                for t in range(T):
                    if lead is not None:
                        rec.cmd_vx[t] = torch.minimum(cmd_vx[t], followed + lead)
                    task.cmd = torch.stack([rec.cmd_vx[t], zeros, zeros], 1)
                    r = task.step(self.policy(obs))
                    # final_priv holds the state this step reached, before a fallen env's reset.
                    rec.vx[t] = r.final_priv[:, ivx]
                    rec.vy[t] = r.final_priv[:, ivy]
                    if lead is not None:
                        followed += alpha * (rec.vx[t] - followed)
                    rec.power[t] = sim.power
                    first = r.terminated & (rec.fell_at == T)
                    rec.fell_at = torch.where(first, t, rec.fell_at)
                    # A fallen env was reset inside the step: its torques are the new episode's.
                    watch.update(t, rec.fell_at > t)
                    obs = r.obs
                    if bar is not None and ((t + 1) % refresh == 0 or t + 1 == T):
                        bar.update(t + 1, {"envs": n, "fell": int((rec.fell_at < T).sum())})
            rec.torque_at, rec.torque_frac = watch.at, watch.frac
        finally:
            # The CPU backend's thread pool; a protocol builds a fresh simulator per batch.
            close = getattr(sim, "close", None)
            if close is not None:
                close()
        return rec

    def _progress(self, total: int, label: str):
        import contextlib

        if self.progress_factory is None:
            return contextlib.nullcontext(None)
        return self.progress_factory(total, label)
