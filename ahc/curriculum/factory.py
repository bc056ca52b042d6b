"""Building the curricula from the config (validated by :mod:`ahc.curriculum.config`).

:func:`build_curricula` is what the environment and trainer call::

    velocity, payload, gate = build_curricula(cfg, num_envs=4096, device=placement.device)
"""

from __future__ import annotations

import logging
import math
from typing import NamedTuple

import torch
from omegaconf import DictConfig

from ahc.curriculum.base import VelocityCurriculum
from ahc.curriculum.command_grid import CommandGrid, GridSpec
from ahc.curriculum.elo import EloCurriculum
from ahc.curriculum.gate import GateParams, SuccessGate
from ahc.curriculum.grid import GridCurriculum
from ahc.curriculum.options import PAYLOAD_CURRICULA, VELOCITY_CURRICULA
from ahc.curriculum.payload import FixedPayload, NoPayload, PayloadCurriculum, StagedPayload
from ahc.curriculum.uniform import UniformCurriculum
from ahc.errors import ConfigError
from ahc.placement import stream_seed

log = logging.getLogger(__name__)

# Independent random streams derived from the one `seed`: identifiers, not tunables. Equal
# seeds on two generators would give the command and payload draws the same numbers.
VELOCITY_STREAM, PAYLOAD_STREAM = 0, 1


class Curricula(NamedTuple):
    """What :func:`build_curricula` returns."""

    velocity: VelocityCurriculum
    payload: PayloadCurriculum
    gate: SuccessGate


def build_grid(cfg: DictConfig, device: torch.device) -> CommandGrid:
    return CommandGrid(GridSpec.from_cfg(cfg.commands), device=device)


def settle_delay(cfg: DictConfig) -> float:
    """Training iterations one command segment lasts: ``env.resample_s`` over an iteration's
    simulated time (``algo.num_steps`` control steps of ``sim.dt · sim.decimation``). A matchup's
    verdict comes this long after its command was sampled: 20.8 at 10 s and 24 × 20 ms."""
    iteration_s = int(cfg.algo.num_steps) * float(cfg.sim.dt) * int(cfg.sim.decimation)
    return float(cfg.env.resample_s) / iteration_s


def segment_iterations(cfg: DictConfig) -> int:
    """:func:`settle_delay` in whole iterations (at least 1)."""
    return max(1, round(settle_delay(cfg)))


class EloSchedule(NamedTuple):
    """The Elo curriculum's gain and update period, resolved against the preset."""

    k: float
    update_every: int


def elo_schedule(node: DictConfig, cfg: DictConfig) -> EloSchedule:
    """``update_every: segment`` is :func:`segment_iterations`. ``k: auto`` is the largest K whose
    delayed rating loop keeps a gain margin of ``gain_margin`` at the preset's settle delay: the
    loop (rating → PFSP's tasks → matchups → rating) moves the policy rating by ``loop_gain``·K
    of its error per update, from the error of L = ⌈d / update_every⌉ updates earlier, and
    x_{n+1} = x_n − G x_{n−L} is stable while G < 2 cos(Lπ / (2L + 1)) (Levin & May 1976; ≈
    π / (2L + 1) for a large L). A node without these keys (a run's config from before them)
    reads as the first study's: its K, every iteration."""
    every = node.get("update_every", 1)
    every = segment_iterations(cfg) if every == "segment" else int(every)
    k = node.k
    if k == "auto":
        lag = max(1, math.ceil(settle_delay(cfg) / every))
        critical = 2.0 * math.cos(lag * math.pi / (2 * lag + 1))
        k = critical / (float(node.gain_margin) * float(node.loop_gain))
    return EloSchedule(float(k), every)


def velocity_curriculum_from(
    node: DictConfig, grid: CommandGrid, *, seed: int, schedule: EloSchedule | None = None
) -> VelocityCurriculum:
    """A velocity curriculum from one ``curriculum`` group node (also used by the demo);
    ``schedule``: the Elo curriculum's K and update period (:func:`elo_schedule`; None: the
    node's own ``k``, every iteration)."""
    name, dev = node.name, grid.device
    if name == "elo":
        schedule = schedule or EloSchedule(float(node.k), 1)
        return EloCurriculum(
            grid,
            k=schedule.k,
            tau=node.tau,
            delta=node.delta,
            alpha=node.alpha,
            beta=node.beta,
            initial_rating=node.initial_rating,
            new_task_rating=node.new_task_rating,
            policy_score=node.policy_score,
            participants=node.participants,
            seed=seed,
            device=dev,
            update_every=schedule.update_every,
        )
    if name == "grid":
        return GridCurriculum(grid, increment=node.increment, rule=node.rule, seed=seed, device=dev)
    if name == "uniform":
        return UniformCurriculum(grid, seed=seed, device=dev)
    raise ConfigError(f"curriculum.name={name!r}: must be one of {', '.join(VELOCITY_CURRICULA)}")


def build_velocity_curriculum(
    cfg: DictConfig, device: torch.device, *, seed: int | None = None
) -> VelocityCurriculum:
    grid = build_grid(cfg, device)
    seed = stream_seed(cfg.seed if seed is None else seed, VELOCITY_STREAM)
    schedule = None
    if cfg.curriculum.name == "elo":
        schedule = elo_schedule(cfg.curriculum, cfg)
        log.info("Elo curriculum: K = %.3g, ratings updated every %d iteration(s)", *schedule)
    return velocity_curriculum_from(cfg.curriculum, grid, seed=seed, schedule=schedule)


def stage_win_rate(cfg: DictConfig, gate_share: float | None = None) -> float:
    """Eq 10's c as the staged payload compares it: ``payload.advance.win_rate``, a level of
    tracking measured with a gate that rejected almost nothing, times (1 − the share of tracked
    matchups the gate rejects): ``gate.reject_share`` where the gate's ``follow`` rule holds it
    (every task's win rate then reads that much lower at the same tracking), or ``gate_share``."""
    c = float(cfg.payload.advance.win_rate)
    g = cfg.gate
    if gate_share is None:
        following = bool(g.in_success) and g.get("threshold", "fixed") == "follow"
        gate_share = float(g.reject_share) if following else 0.0
    return c * (1.0 - gate_share)


def build_payload_curriculum(
    cfg: DictConfig,
    device: torch.device,
    *,
    seed: int | None = None,
    num_tasks: int | None = None,
    gate_share: float | None = None,
) -> PayloadCurriculum:
    """``num_tasks``: the velocity grid's cells, whose per-task counts the staged curriculum
    keeps (default: the cells of ``cfg.commands``' grid); ``gate_share``: see
    :func:`stage_win_rate`."""
    p = cfg.payload
    seed = stream_seed(cfg.seed if seed is None else seed, PAYLOAD_STREAM)
    if p.name == "staged":
        stages = [(list(s.ranges), list(s.weights)) for s in p.stages]
        a = p.advance
        return StagedPayload(
            stages,
            win_rate=stage_win_rate(cfg, gate_share),
            window=a.window,
            epsilon=a.epsilon,
            statistic=a.statistic,
            num_tasks=build_grid(cfg, device).n_cells if num_tasks is None else num_tasks,
            seed=seed,
            device=device,
        )
    if p.name == "fixed":
        return FixedPayload(list(p.range), seed=seed, device=device)
    if p.name == "none":
        return NoPayload(seed=seed, device=device)
    raise ConfigError(f"payload.name={p.name!r}: must be one of {', '.join(PAYLOAD_CURRICULA)}")


def build_gate(cfg: DictConfig, num_envs: int, device: torch.device) -> SuccessGate:
    return SuccessGate(GateParams.from_cfg(cfg), num_envs, device=device)


def build_curricula(
    cfg: DictConfig, num_envs: int = 0, *, device: torch.device, seed: int | None = None
) -> Curricula:
    """The velocity curriculum, payload curriculum and success gate of a composed config.

    ``num_envs`` sizes the gate's segment accumulator (0: the gate's per-step reward and
    verdict functions only). ``device``: where the run's tensors live, resolved once
    (:class:`ahc.placement.Placement`).
    Each stateful object gets its own generator, seeded from ``seed`` (default ``cfg.seed``; a
    data-parallel rank's own) and its stream.
    """
    velocity = build_velocity_curriculum(cfg, device, seed=seed)
    return Curricula(
        velocity=velocity,
        payload=build_payload_curriculum(cfg, device, seed=seed, num_tasks=velocity.grid.n_cells),
        gate=build_gate(cfg, num_envs, device),
    )
