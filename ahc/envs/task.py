"""The Go2 payload velocity-tracking task, in torch, over any :class:`~ahc.envs.sim.base.Simulator`.

One control step: PD targets from the action → simulator → state → rewards, success-gate signals,
terminations → finished command segments handed to the curriculum → observations → resets of
the envs that ended. Everything is masked over all envs (no index lists), so that on a GPU the
step never waits for the host, and every state tensor is updated in place (``copy_``, never
reassigned), so that the step can be captured in a CUDA graph and replayed (``ahc.rl.rollout``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ParamSpec, TypeVar

import torch
from tensordict import TensorDict

from ahc.curriculum.gate import SegmentLog
from ahc.envs.episode_stats import EpisodeStats
from ahc.envs.gait import GaitClock
from ahc.envs.observations import BEHAVIOUR_KEYS, OBS_DIM, PRIVILEGED_KEYS, ObservationBuilder
from ahc.envs.rewards import RewardConstants, RewardFunction, RewardInputs
from ahc.envs.rotations import rotate_inverse, yaw_quat
from ahc.envs.sim.base import SimParams, Simulator
from ahc.generators import make_generator
from ahc.inplace import load_tree, masked_copy_

GRAVITY_DOWN = (0.0, 0.0, -1.0)


@dataclass
class StepResult:
    """What one control step returns to the learner."""

    obs: torch.Tensor  # (N, H·D) policy input for the next action (after resets)
    priv: torch.Tensor  # (N, 5) z_p for the next action (after resets)
    reward: torch.Tensor  # (N,)
    terminated: torch.Tensor  # (N,) bool: fall or physics blow-up (no bootstrap)
    truncated: torch.Tensor  # (N,) bool: time-out (bootstrap from final_obs)
    final_obs: torch.Tensor | None  # (N, H·D) observation reached by this step, before any reset
    final_priv: torch.Tensor | None  # (N, 5); both None: not given (PPO then bootstraps from V(s_t))


# The physics parameters a reset draws from env.randomize's ranges (SimParams' names).
RANDOMIZED = ("friction", "contact_damping", "kp_factor", "kd_factor", "motor_strength")


_P = ParamSpec("_P")
_R = TypeVar("_R")


def _fused(fn: Callable[_P, _R], compiled: bool) -> Callable[_P, _R]:
    """``fn`` itself, or ``fn`` compiled by torch.compile (``env.compile``)."""
    return torch.compile(fn) if compiled else fn


def _affine(lo_hi, u: torch.Tensor) -> torch.Tensor:
    """``u`` uniform in [0, 1) mapped onto [lo, hi)."""
    lo, hi = (float(v) for v in lo_hi)
    return lo + (hi - lo) * u


class VelocityTask:
    """Batched Go2 velocity tracking with payloads, gait commands and curriculum hooks.

    ``velocity``, ``payload`` and ``gate`` are the curriculum objects (:mod:`ahc.curriculum`);
    the task samples commands and payloads from them and reports every finished matchup.
    """

    def __init__(self, cfg, sim: Simulator, velocity, payload, gate, *, seed: int):
        self.cfg, self.sim = cfg.env, sim
        self.velocity, self.payload, self.gate = velocity, payload, gate
        env = cfg.env
        self.device = device = sim.device
        self.num_envs = n = sim.num_envs
        self.generator = make_generator(seed, device)
        self.dt = sim.dt * sim.decimation
        self.max_episode_steps = max(1, round(env.episode_length_s / self.dt))
        self.resample_steps = max(1, round(env.resample_s / self.dt))
        self.push_steps = max(1, round(env.randomize.push_interval_s / self.dt))

        robot = sim.robot
        self.default_q = torch.as_tensor(robot.default_joint_pos, dtype=torch.float32, device=device)
        self.default_qpos = torch.as_tensor(robot.default_qpos, dtype=torch.float32, device=device)
        scale = torch.full((12,), float(env.action.scale), device=device)
        scale[0::3] *= float(env.action.hip_scale_factor)
        self.action_scale = scale

        self.gait = GaitClock(
            n,
            device,
            dt=self.dt,
            trot_offset=env.gait.trot_offset,
            duration=env.gait.duration,
            kappa=env.gait.kappa,
        )
        self.obs = ObservationBuilder(env.observation, env.history, n, device, self.generator)
        rw = env.rewards
        lo, hi = (torch.as_tensor(r, dtype=torch.float32, device=device) for r in robot.joint_range.T)
        mid, half = (lo + hi) / 2, (hi - lo) / 2 * float(rw.soft_dof_pos_limit)
        constants = RewardConstants(
            dt=self.dt,
            tracking_sigma=rw.tracking_sigma,
            gait_force_sigma=rw.gait_force_sigma,
            gait_vel_sigma=rw.gait_vel_sigma,
            base_height_target=env.base_height_target,
            contact_force=rw.contact_force,
            collision_force=rw.collision_force,
            foot_radius=robot.foot_radius,
            dof_lower=mid - half,
            dof_upper=mid + half,
            front_sign=torch.tensor([1.0, 1.0, -1.0, -1.0], device=device),  # FL, FR, RL, RR
            left_sign=torch.tensor([1.0, -1.0, 1.0, -1.0], device=device),
        )
        self.reward_fn = RewardFunction(
            self._reward_scales(cfg),
            constants,
            combine=rw.combine,
            sigma_neg=rw.sigma_neg,
        )
        self.behaviour_lo = torch.tensor([env.behaviour[k][0] for k in BEHAVIOUR_KEYS], device=device)
        self.behaviour_hi = torch.tensor([env.behaviour[k][1] for k in BEHAVIOUR_KEYS], device=device)
        self.behaviour_nominal = torch.tensor(list(env.behaviour.nominal), device=device)
        # Constants built once: a torch.tensor(...) per step is a host-to-device copy on a GPU.
        self._down = torch.tensor(GRAVITY_DOWN, device=device).expand(n, 3)
        self._com_half = torch.tensor(list(env.randomize.payload_com), device=device)
        # The randomisation ranges as numbers (what the fused resets read, not the config).
        rnd = env.randomize
        self._ranges = {k: (float(rnd[k][0]), float(rnd[k][1])) for k in RANDOMIZED}
        self._ranges["init_joint"] = (-float(rnd.init_joint_noise), float(rnd.init_joint_noise))
        self._ranges["init_base_vel"] = (-float(rnd.init_base_vel), float(rnd.init_base_vel))
        self._ranges["push"] = (-float(rnd.push_max_vel), float(rnd.push_max_vel))
        self._random_yaw = bool(rnd.init_random_yaw)
        # The actuator's motor offsets (actuator=network, dc_motor): drawn only where its range is
        # not zero, after every other draw, so that the first study's random stream is unchanged.
        act = sim.actuator
        self._offsets = act.randomizes_offset
        self._ranges["motor_offset"] = act.motor_offset
        self._action_clip = float(env.action.clip)
        term = env.termination
        bounds = ("min_base_height", "max_tilt", "max_base_speed", "max_joint_speed")
        self._limits = _Limits(
            **{k: float(term[k]) for k in bounds},
            trunk_contact=bool(term.trunk_contact),
            contact_force=float(rw.contact_force),
        )
        # env.compile: each part of the step between two random draws (or simulator calls), ~700
        # small kernels a step on a GPU in all, fused by torch.compile into a few each.
        fuse = bool(env.compile)
        self._begin = _fused(self._begin_eager, fuse)
        self._measure = _fused(self._measure_eager, fuse)
        self._book = _fused(self._book_eager, fuse)
        self._observe_push = _fused(self._observe_push_eager, fuse)
        self._push = _fused(self._push_eager, fuse)
        self._apply_reset = _fused(self._apply_reset_eager, fuse)
        self._apply_commands = _fused(self._apply_commands_eager, fuse)
        self._observe_reset = _fused(self._observe_reset_eager, fuse)

        zeros = lambda *s: torch.zeros(*s, device=device)  # noqa: E731
        steps = lambda: torch.zeros(n, dtype=torch.long, device=device)  # noqa: E731
        # Every per-env tensor the next step reads, declared once under its checkpoint key
        # (_persist): save and load walk _persistent, an episode's reset zeroes _per_episode.
        self._persistent = TensorDict({}, batch_size=[n])
        self._per_episode = TensorDict({}, batch_size=[n])
        self.episode_step = self._persist("episode_step", steps(), per_episode=True)
        self.segment_step = self._persist("segment_step", steps())
        self.cell = self._persist("cell", steps())
        self.cmd = self._persist("cmd", zeros(n, 3))
        self.behaviour = self._persist("behaviour", zeros(n, 7))
        self.action = self._persist("action", zeros(n, 12), per_episode=True)
        self.last_action = self._persist("last_action", zeros(n, 12), per_episode=True)
        self.last_last_action = self._persist("last_last_action", zeros(n, 12), per_episode=True)
        self.last_dof_vel = self._persist("last_dof_vel", zeros(n, 12), per_episode=True)
        self.params = SimParams(
            payload_mass=zeros(n),
            payload_com=zeros(n, 3),
            friction=zeros(n),
            contact_damping=zeros(n),
            kp_factor=torch.ones(n, device=device),
            kd_factor=torch.ones(n, device=device),
            motor_strength=torch.ones(n, 12, device=device),
        )
        self._persistent["params"] = TensorDict(self.params.tensors(), batch_size=[n])
        self._persist("gait_phase", self.gait.phase)
        self._persist("history", self.obs.history)
        # Fixed commands (evaluation, play): when set, resampling keeps these instead of the
        # curriculum's (command, payload) or the uniform draw (behaviour).
        self.fixed_command: torch.Tensor | None = None
        self.fixed_payload: torch.Tensor | None = None
        self.fixed_behaviour: torch.Tensor | None = None
        self.randomize = True
        self.stats = EpisodeStats(n, device, terms=list(self.reward_fn.scales))
        self.segment_log = SegmentLog(int(cfg.gate.log_segments), device)
        self._started = False

    def _persist(self, key: str, tensor: torch.Tensor, *, per_episode: bool = False) -> torch.Tensor:
        """Declare ``tensor`` part of the task's state, saved and loaded under ``key``; returns it.

        From then on it is updated in place only (a captured CUDA graph reads it by address, and
        the tables hold this very tensor). ``per_episode``: zeroed when an env's episode starts.
        """
        self._persistent[key] = tensor
        if per_episode:
            self._per_episode[key] = tensor
        return tensor

    # ------------------------------------------------------------------ config helpers
    @staticmethod
    def _reward_scales(cfg) -> dict[str, float]:
        scales = dict(cfg.env.rewards.scales)
        if cfg.gate.in_reward:
            scales["energy"] = float(cfg.gate.reward_weight)
        return scales

    @property
    def num_obs(self) -> int:
        return self.obs.history.shape[1] * OBS_DIM

    num_priv = len(PRIVILEGED_KEYS)
    num_actions = 12

    # ------------------------------------------------------------------ state read-out
    def _state_eager(self, qpos, qvel) -> dict[str, torch.Tensor]:
        finite = torch.isfinite(qpos).all(1) & torch.isfinite(qvel).all(1)
        lim = self._limits
        blown = ~finite
        blown |= torch.linalg.vector_norm(torch.nan_to_num(qvel[:, :3], nan=0.0), dim=1) > lim.max_base_speed
        blown |= torch.nan_to_num(qvel[:, 6:], nan=0.0).abs().amax(1) > lim.max_joint_speed
        qpos, qvel = torch.nan_to_num(qpos), torch.nan_to_num(qvel)
        quat = qpos[:, 3:7]
        down = self._down
        return {
            "blown": blown,
            "base_pos": qpos[:, :3],
            "base_quat": quat,
            "lin_vel": rotate_inverse(quat, qvel[:, :3]),
            "ang_vel": qvel[:, 3:6],
            "gravity": rotate_inverse(quat, down),
            "dof_pos": qpos[:, 7:],
            "dof_vel": qvel[:, 6:],
        }

    def _privileged(self, s) -> torch.Tensor:
        p = self.params
        return torch.stack(
            [p.friction, p.contact_damping, p.payload_mass, s["lin_vel"][:, 0], s["lin_vel"][:, 1]], dim=1
        )

    def _observe(self, s, noise) -> torch.Tensor:
        return self.obs.build(
            noise=noise,
            gravity=s["gravity"],
            cmd=self.cmd,
            behaviour=self.behaviour,
            dof_pos_rel=s["dof_pos"] - self.default_q,
            dof_vel=s["dof_vel"],
            last_action=self.action,
            clock=self.gait.clock(),
        )

    # ------------------------------------------------------------------ resets
    def reset(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Reset every env; returns the first (obs, priv)."""
        everyone = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        self._reset_envs(everyone)
        if not self._started and self.cfg.random_initial_episode_time:
            # Spread episode ends over the first episode so matchups don't arrive in waves.
            self.episode_step.random_(0, self.max_episode_steps, generator=self.generator)
            torch.remainder(self.episode_step, self.resample_steps, out=self.segment_step)
        self._started = True
        s = self._state_eager(self.sim.qpos, self.sim.qvel)  # once a run: not worth a compile
        self.obs.refill(self._observe(s, self.obs.draw()), everyone)
        return self.obs.flat(), self._privileged(s)

    def _reset_envs(self, mask: torch.Tensor) -> None:
        # Every random number first, in the order the resets have always drawn them (the stream is
        # the same); then the arithmetic and masked writes, which env.compile fuses.
        draws = self._draw_reset()
        commands = self._draw_commands()
        qpos, qvel = self._apply_reset(mask, draws, commands)
        self.sim.set_params(mask, self.params)
        self.sim.reset(mask, qpos, qvel)

    def _draw_reset(self) -> dict:
        """A reset's random numbers for every env (the mask picks later): payload, physics
        parameters and initial state, uniform in [0, 1) (None where not randomised)."""
        n, dev, g = self.num_envs, self.device, self.generator
        draws: dict = {"mass": self.payload.draw(n) if self.fixed_payload is None else None}
        if self.randomize:
            for key, shape in (("com", (n, 3)), ("friction", (n,)), ("contact_damping", (n,)),
                               ("kp_factor", (n,)), ("kd_factor", (n,)), ("motor_strength", (n, 12)),
                               ("joint", (n, 12)), ("base_vel", (n, 2))):  # fmt: skip
                draws[key] = torch.rand(shape, device=dev, generator=g)
            if self._random_yaw:
                draws["yaw"] = torch.rand((n,), device=dev, generator=g)
            if self._offsets:
                draws["motor_offset"] = torch.rand((n, 12), device=dev, generator=g)
        return draws

    def _draw_commands(self) -> tuple:
        n = self.num_envs
        v = self.velocity.draw(n)
        u = (
            None
            if self.fixed_behaviour is not None
            else torch.rand(n, 7, device=self.device, generator=self.generator)
        )
        return v, u

    def _apply_reset_eager(
        self, mask: torch.Tensor, d: dict, commands: tuple
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """A reset's writes from its draws: parameters merged into ``params``, the commands, the
        per-episode buffers; returns the initial (qpos, qvel) for the simulator."""
        n, dev, r = self.num_envs, self.device, self._ranges
        mass = self.payload.pick(d["mass"]) if self.fixed_payload is None else self.fixed_payload.expand(n)
        if self.randomize:
            new = SimParams(
                payload_mass=mass,
                payload_com=(2 * d["com"] - 1) * self._com_half,
                **{k: _affine(r[k], d[k]) for k in RANDOMIZED},
                motor_offset=_affine(r["motor_offset"], d["motor_offset"]) if self._offsets else None,
            )
        else:
            mid = lambda k: torch.full((n,), sum(r[k]) / 2, device=dev)  # noqa: E731
            new = SimParams(
                payload_mass=mass,
                payload_com=torch.zeros(n, 3, device=dev),
                friction=mid("friction"),
                contact_damping=mid("contact_damping"),
                kp_factor=torch.ones(n, device=dev),
                kd_factor=torch.ones(n, device=dev),
                motor_strength=torch.ones(n, 12, device=dev),
            )
        _merge_params(mask, new, self.params)

        qpos = self.default_qpos.expand(n, -1).clone()
        qvel = torch.zeros(n, self.sim.qvel.shape[1], device=dev)
        if self.randomize:
            qpos[:, 7:] += _affine(r["init_joint"], d["joint"])
            qvel[:, :2] = _affine(r["init_base_vel"], d["base_vel"])
            if self._random_yaw:
                qpos[:, 3:7] = yaw_quat(_affine((-torch.pi, torch.pi), d["yaw"]))

        self._apply_commands_eager(mask, *commands)
        self._per_episode.masked_fill_(mask, 0)
        self.gait.reset(mask)
        self.stats.reset(mask)
        return qpos, qvel

    def _resample_commands(self, mask: torch.Tensor) -> None:
        self._apply_commands(mask, *self._draw_commands())

    def _apply_commands_eager(self, mask: torch.Tensor, v, u) -> None:
        n = self.num_envs
        cell, cmd = self.velocity.pick(v, mask)
        if self.fixed_command is not None:
            cmd = self.fixed_command.expand(n, 3)
        if u is None:
            assert self.fixed_behaviour is not None  # u is drawn unless it is fixed (_draw_commands)
            b = self.fixed_behaviour.expand(n, 7)
        else:
            b = self.behaviour_lo + (self.behaviour_hi - self.behaviour_lo) * u
        masked_copy_(self.cell, mask, cell)
        masked_copy_(self.cmd, mask, cmd)
        masked_copy_(self.behaviour, mask, b)
        self.segment_step.masked_fill_(mask, 0)
        self.gate.reset(mask)

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict:
        """Every buffer and generator the next step reads (the simulator saves its own state)."""
        return {
            **self._persistent.clone().to_dict(),
            "stats": self.stats.state_dict(),
            "segment_log": self.segment_log.state_dict(),
            "generator": self.generator.get_state(),
            "started": self._started,
        }

    def load_state_dict(self, state: dict) -> None:
        params = state.get("params")
        if isinstance(params, dict) and "motor_offset" not in params:  # saved before the field
            state = {
                **state,
                "params": {**params, "motor_offset": torch.zeros_like(params["motor_strength"])},
            }
        load_tree(self._persistent, state, "task state")
        self.stats.load_state_dict(state["stats"])
        self.segment_log.load_state_dict(state["segment_log"])
        self.generator.set_state(state["generator"].cpu())
        self._started = bool(state["started"])

    @staticmethod
    def portable_state(state: dict) -> dict:
        """:meth:`state_dict`'s output less everything per env: the segment log and the
        generator, what a portable checkpoint keeps (:meth:`load_portable_state_dict`). The
        episode sums' totals are left out too: :meth:`EpisodeStats.pop` empties them every
        iteration, before a checkpoint is taken."""
        return {"segment_log": state["segment_log"], "generator": state["generator"]}

    def load_portable_state_dict(self, state: dict) -> None:
        """:meth:`portable_state`'s output: the envs keep the state they have (:meth:`reset` them)."""
        self.segment_log.load_state_dict(state["segment_log"])
        self.generator.set_state(state["generator"].cpu())

    # ------------------------------------------------------------------ the step
    def _measure_eager(
        self, qpos, qvel, power, total_mass, torque, foot_pos, foot_vel, foot_force, leg_force, trunk_force
    ) -> dict:
        """One step's state, rewards (Eqs 11–12 and the terms), gate signals and terminations from
        the simulator's outputs; writes nothing (what env.compile fuses)."""
        s = self._state_eager(qpos, qvel)
        blown = s["blown"]
        power = torch.nan_to_num(power)
        # Eqs 11–12 per step; the step's signals are added to the segment after the reward terms
        # (blown envs are reset without a verdict).
        vx, wz = s["lin_vel"][:, 0], s["ang_vel"][:, 2]
        gate_r = self.gate.rewards(vx, wz, self.cmd[:, 0], self.cmd[:, 2], power, total_mass)
        inputs = RewardInputs(
            cmd=self.cmd,
            behaviour=self.behaviour,
            base_pos=s["base_pos"],
            base_quat=s["base_quat"],
            lin_vel=s["lin_vel"],
            ang_vel=s["ang_vel"],
            gravity=s["gravity"],
            dof_pos=s["dof_pos"],
            dof_vel=s["dof_vel"],
            last_dof_vel=self.last_dof_vel,
            torque=torch.nan_to_num(torque),
            action=self.action,
            last_action=self.last_action,
            last_last_action=self.last_last_action,
            foot_pos=torch.nan_to_num(foot_pos),
            foot_vel=torch.nan_to_num(foot_vel),
            foot_force=torch.nan_to_num(foot_force),
            leg_force=torch.nan_to_num(leg_force),
            foot_phase=self.gait.foot_phase,
            desired_contact=self.gait.desired_contact(),
            r_en=gate_r[:, 2].float(),
        )
        reward, terms, raw = self.reward_fn(inputs)
        signals = self.gate.signals(gate_r, power, vx, wz, raw)
        reward = torch.where(blown, torch.zeros_like(reward), reward)

        lim = self._limits
        fell = s["base_pos"][:, 2] < lim.min_base_height
        fell |= torch.acos((-s["gravity"][:, 2]).clamp(-1.0, 1.0)) > lim.max_tilt
        if lim.trunk_contact:
            fell |= torch.nan_to_num(trunk_force) > lim.contact_force
        fell &= ~blown
        timeout = (self.episode_step >= self.max_episode_steps) & ~fell & ~blown
        terminated = fell | blown
        done = terminated | timeout
        segment_end = (done | (self.segment_step >= self.resample_steps)) & ~blown
        return dict(s=s, power=power, reward=reward, terms=terms, signals=signals, fell=fell,
                    timeout=timeout, terminated=terminated, done=done, segment_end=segment_end)  # fmt: skip

    def _book_eager(self, m: dict, total_mass: torch.Tensor) -> None:
        """The step's measurements into the gate's segments, the curriculum's matchups, the
        segment log and the episode sums (in place; what env.compile fuses with _measure's)."""
        s, fell, segment_end = m["s"], m["fell"], m["segment_end"]
        self.gate.accumulate(m["signals"])
        self.last_dof_vel.copy_(s["dof_vel"])
        # A matchup ends at a resample, a time-out or a fall (a fall is a loss).
        steps = self.gate.steps.clone()
        success, means = self.gate.finish(segment_end, fell, total_mass)
        self.velocity.record(self.cell, success, segment_end)
        self.segment_log.record(segment_end, means, total_mass, self.cmd, success, fell, steps)
        self.stats.add(m["reward"], m["terms"], s, self.cmd, m["power"], total_mass, self.dt, s["blown"])
        self.stats.finish(m["done"], fell, s["blown"], self.episode_step)

    def _begin_eager(self, action: torch.Tensor) -> torch.Tensor:
        """The step's bookkeeping before physics: the action history, the clocks; returns the
        joint targets."""
        self.last_last_action.copy_(self.last_action)
        self.last_action.copy_(self.action)
        self.action.copy_(action.clamp(-self._action_clip, self._action_clip))
        self.episode_step += 1
        self.segment_step += 1
        self.gait.advance(self.behaviour[:, 1])
        return self.default_q + self.action * self.action_scale

    def _observe_push_eager(self, s: dict, noise) -> tuple[torch.Tensor, torch.Tensor]:
        """z_p and the history with o_t appended, as the step reached them (before any reset)."""
        return self._privileged(s), self.obs.push(self._observe(s, noise))

    def _push_eager(self, done, kick, qpos, qvel) -> tuple:
        """Every push interval (not on a reset step) a planar base velocity from ``kick``,
        uniform in [0, 1): the (mask, qpos, qvel) for the simulator's reset."""
        push = (torch.remainder(self.episode_step, self.push_steps) == 0) & ~done
        qvel_push = qvel.clone()
        qvel_push[:, :2] += _affine(self._ranges["push"], kick)
        return push, qpos.clone(), qvel_push

    def _observe_reset_eager(self, done, final_priv, qpos, qvel, noise) -> tuple[torch.Tensor, torch.Tensor]:
        """The next (obs, priv): the reset envs' from their new state, the others' as reached."""
        s = self._state_eager(qpos, qvel)
        obs = self.obs.refill(self._observe(s, noise), done)
        return obs, torch.where(done[:, None], self._privileged(s), final_priv)

    def step(self, action: torch.Tensor) -> StepResult:
        # Random draws stay outside the compiled functions (Dynamo breaks its graph at a seeded
        # draw), each at the point of the step where it has always been drawn.
        sim = self.sim
        sim.step(self._begin(action))
        total_mass = sim.total_mass
        m = self._measure(
            sim.qpos, sim.qvel, sim.power, total_mass, sim.torque, sim.foot_pos, sim.foot_vel,
            sim.foot_force, sim.leg_force, sim.trunk_force,
        )  # fmt: skip
        self._book(m, total_mass)
        s, done = m["s"], m["done"]
        final_priv, final_obs = self._observe_push(s, self.obs.draw())
        if self.randomize and self._ranges["push"][1] > 0:
            kick = torch.rand((self.num_envs, 2), device=self.device, generator=self.generator)
            sim.reset(*self._push(done, kick, sim.qpos, sim.qvel))
        self._resample_commands((self.segment_step >= self.resample_steps) & ~done)
        self._reset_envs(done)
        obs, priv = self._observe_reset(done, final_priv, sim.qpos, sim.qvel, self.obs.draw())
        return StepResult(
            obs=obs,
            priv=priv,
            reward=m["reward"],
            terminated=m["terminated"],
            truncated=m["timeout"],
            final_obs=final_obs,
            final_priv=final_priv,
        )


@dataclass(frozen=True)
class _Limits:
    """Termination thresholds, as numbers: read per step inside env.compile's fused code."""

    min_base_height: float
    max_tilt: float
    max_base_speed: float
    max_joint_speed: float
    trunk_contact: bool
    contact_force: float


def _merge_params(mask: torch.Tensor, new: SimParams, dst: SimParams) -> None:
    for name, tensor in dst.tensors().items():
        masked_copy_(tensor, mask, getattr(new, name))
