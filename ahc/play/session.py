"""The envs of ``ahc play``: stepped one control step at a time under commands that change live.

No viewer here: :class:`PlaySession` builds its envs with :class:`~ahc.eval.evaluator.Evaluator`
(evaluation physics, the deterministic policy, fixed commands), lets the caller change the
velocity, behaviour and payload commands between any two steps, push the robots or reset them,
and reports what a person watching wants to read (:class:`Readout`) and the bodies' poses to draw.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import mujoco
import numpy as np
import torch
from omegaconf import DictConfig

from ahc.envs.observations import BEHAVIOUR_KEYS, PRIVILEGED_KEYS
from ahc.envs.rotations import yaw
from ahc.eval.evaluator import Evaluator

# Episodes of a play session never time out and never resample their command (a fall still
# resets): a step count no session reaches.
FOREVER = 2**62


@dataclass
class Readout:
    """One env's state for the readouts: commands in force and the measured response."""

    time_s: float  # simulated time since the session started (s)
    command: tuple[float, float, float]  # v_x, v_y (m/s), ω_z (rad/s) in force
    measured: tuple[float, float, float]  # base-frame v_x, v_y, yaw rate, means over the window
    power_w: float  # Eq 13, mean over the window (W)
    payload_kg: float
    step_frequency_hz: float  # the behaviour command's gait frequency
    gait_phase: float  # the gait clock, in [0, 1): FL and RR lift off at trot_offset
    contact: tuple[bool, ...]  # feet FL, FR, RL, RR touching the ground (last step)
    stance: tuple[bool, ...]  # feet the gait clock wants on the ground
    falls: int  # falls of this env since the session started (each resets it)
    falls_total: int  # over all envs


class PlaySession:
    """``cfg.play.num_envs`` envs at evaluation physics, stepped with ``policy``."""

    def __init__(self, cfg: DictConfig, policy, device: torch.device | str):
        pcfg = cfg.play
        self.evaluator = ev = Evaluator(cfg, policy, device)
        self.policy = policy
        self.device = dev = ev.device
        self.dt = ev.dt
        self.num_envs = n = int(pcfg.num_envs)
        command = [float(v) for v in pcfg.command]
        payload = float(pcfg.payload_kg)
        self.sim, self.task = ev.build(torch.full((n,), payload), torch.full((n,), command[0]), FOREVER)
        # ev.build fixed v_x only (eval's protocols hold v_y = ω_z = 0).
        self.set_command(*command)
        self.set_payload(payload)
        self.behaviour_lo = [float(cfg.env.behaviour[k][0]) for k in BEHAVIOUR_KEYS]
        self.behaviour_hi = [float(cfg.env.behaviour[k][1]) for k in BEHAVIOUR_KEYS]
        self.behaviour_nominal = [float(v) for v in cfg.env.behaviour.nominal]
        self.set_behaviour(self.behaviour_nominal)
        self._ivx, self._ivy = PRIVILEGED_KEYS.index("v_x"), PRIVILEGED_KEYS.index("v_y")
        self._window = max(1, ev.steps(pcfg.window_s))
        self._everyone = torch.ones(n, dtype=torch.bool, device=dev)
        # A MjData of the shared model, for the bodies' poses (kinematics only: the payload's
        # mass, which differs per env model, does not move anything here).
        self._model = self.sim.robot.model
        self._data = mujoco.MjData(self._model)
        self.falls = torch.zeros(n, dtype=torch.long)
        self.steps = 0
        self.reset()

    # ------------------------------------------------------------------ commands
    @property
    def command(self) -> tuple[float, float, float]:
        vx, vy, wz = (float(v) for v in self.task.fixed_command[0])
        return vx, vy, wz

    def set_command(self, vx: float, vy: float, wz: float) -> None:
        """Velocity command of every env, from the next step on (and after resets)."""
        cmd = torch.tensor([[vx, vy, wz]], dtype=torch.float32, device=self.device)
        self.task.fixed_command = cmd
        self.task.cmd.copy_(cmd.expand(self.num_envs, 3))

    def set_behaviour(self, values) -> None:
        """Behaviour command b (7 values, BEHAVIOUR_KEYS order) of every env, live."""
        b = torch.tensor([list(values)], dtype=torch.float32, device=self.device)
        self.task.fixed_behaviour = b
        self.task.behaviour.copy_(b.expand(self.num_envs, 7))

    @property
    def payload_kg(self) -> float:
        return float(self.task.fixed_payload[0])

    def set_payload(self, kg: float) -> None:
        """Payload of every env, live: the box's mass and inertia change at the next step."""
        mass = torch.tensor([kg], dtype=torch.float32, device=self.device)
        self.task.fixed_payload = mass
        self.task.params.payload_mass.fill_(float(kg))
        self.sim.set_params(torch.ones(self.num_envs, dtype=torch.bool), self.task.params)

    # ------------------------------------------------------------------ events
    def reset(self) -> None:
        """Every env back to its start (the commands stay)."""
        self.obs, _ = self.task.reset()
        self._vx: deque[torch.Tensor]
        self._vy: deque[torch.Tensor]
        self._wz: deque[torch.Tensor]
        self._power: deque[torch.Tensor]
        self._vx, self._vy, self._wz, self._power = (deque(maxlen=self._window) for _ in range(4))

    def push(self, forward: float, left: float) -> None:
        """Add a planar base velocity (m/s) given in each robot's heading frame, as training's pushes do."""
        sim = self.sim
        heading = yaw(sim.qpos[:, 3:7])
        c, s = torch.cos(heading), torch.sin(heading)
        qvel = sim.qvel.clone()
        qvel[:, 0] += c * forward - s * left
        qvel[:, 1] += s * forward + c * left
        sim.reset(self._everyone, sim.qpos.clone(), qvel)

    @torch.no_grad()
    def step(self) -> None:
        """One control step of every env with the deterministic policy."""
        r = self.task.step(self.policy(self.obs))
        self.obs = r.obs
        fell = r.terminated.cpu()
        self.falls += fell.long()
        # final_priv is the state the step reached, before a fallen env's reset; the yaw rate of
        # a reset env is its fresh state's, so it is left out (NaN) for that step.
        self._vx.append(r.final_priv[:, self._ivx].cpu())
        self._vy.append(r.final_priv[:, self._ivy].cpu())
        wz = self.sim.qvel[:, 5].cpu().clone()
        wz[fell] = math.nan
        self._wz.append(wz)
        self._power.append(self.sim.power.cpu().clone())
        self.steps += 1

    # ------------------------------------------------------------------ read-outs
    def readout(self, env: int = 0) -> Readout:
        def mean(buf) -> float:
            if not buf:
                return 0.0
            v = torch.stack(list(buf))[:, env]
            v = v[~torch.isnan(v)]
            return float(v.mean()) if v.numel() else math.nan

        task = self.task
        gait = task.gait
        return Readout(
            time_s=self.steps * self.dt,
            command=self.command,
            measured=(mean(self._vx), mean(self._vy), mean(self._wz)),
            power_w=mean(self._power),
            payload_kg=self.payload_kg,
            step_frequency_hz=float(task.behaviour[env, BEHAVIOUR_KEYS.index("step_frequency")]),
            gait_phase=float(gait.phase[env]),
            contact=tuple(bool(f > 0) for f in self.sim.foot_force[env].cpu()),
            stance=tuple(bool(c > 0.5) for c in gait.desired_contact()[env].cpu()),
            falls=int(self.falls[env]),
            falls_total=int(self.falls.sum()),
        )

    def body_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions (N, nbody, 3) and quaternions w, x, y, z (N, nbody, 4) of every body."""
        qpos = self.sim.qpos.detach().cpu().double().numpy()
        m, d = self._model, self._data
        pos = np.empty((self.num_envs, m.nbody, 3))
        quat = np.empty((self.num_envs, m.nbody, 4))
        for i in range(self.num_envs):
            d.qpos[:] = np.nan_to_num(qpos[i])
            mujoco.mj_kinematics(m, d)
            pos[i], quat[i] = d.xpos, d.xquat
        return pos, quat

    def close(self) -> None:
        close = getattr(self.sim, "close", None)
        if close is not None:
            close()
