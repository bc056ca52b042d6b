"""Building the curricula from the config, and validating every value they read.

:func:`build_curricula` is what the environment and trainer call::

    velocity, payload, gate = build_curricula(cfg, num_envs=4096, device="cuda")

The validator registered here checks ``commands``, ``success``, ``curriculum``, ``payload``,
``gate`` (and ``demo`` when present) when the config is composed, so a bad value is one
:class:`~ahc.errors.ConfigError` line naming the key, the value and what was expected.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

from omegaconf import DictConfig, OmegaConf

from ahc.config import (
    boolean,
    get,
    in_range,
    interval,
    non_negative,
    one_of,
    positive,
    positive_int,
    register_validator,
)
from ahc.curriculum.options import (
    GRID_RULES,
    NEW_TASK_RATINGS,
    PARTICIPANTS,
    PAYLOAD_CURRICULA,
    POLICY_SCORES,
    STAGE_STATISTICS,
    SUCCESS_RULES,
    VELOCITY_CURRICULA,
    cells_along,
    centres_in,
)
from ahc.errors import ConfigError
from ahc.placement import resolve_device, stream_seed

# torch is imported by the builders only: validating a config (`ahc show`) stays torch-free.
if TYPE_CHECKING:
    import torch

    from ahc.curriculum.base import VelocityCurriculum
    from ahc.curriculum.command_grid import CommandGrid
    from ahc.curriculum.gate import SuccessGate
    from ahc.curriculum.payload import PayloadCurriculum

# Independent random streams derived from the one `seed`: identifiers, not tunables. Equal
# seeds on two generators would give the command and payload draws the same numbers.
VELOCITY_STREAM, PAYLOAD_STREAM = 0, 1

# Stage shares are written as decimals (1/3 → 0.333333333333); this absorbs that rounding and
# nothing a user would mean as a different mixture.
WEIGHT_SUM_TOL = 1e-6


class Curricula(NamedTuple):
    """What :func:`build_curricula` returns."""

    velocity: VelocityCurriculum
    payload: PayloadCurriculum
    gate: SuccessGate


def build_grid(cfg: DictConfig, device: str | torch.device | None = None) -> CommandGrid:
    from ahc.curriculum.command_grid import CommandGrid, GridSpec

    return CommandGrid(GridSpec.from_cfg(cfg.commands), device=resolve_device(device or cfg.get("device")))


def velocity_curriculum_from(node: DictConfig, grid: CommandGrid, *, seed: int) -> VelocityCurriculum:
    """A velocity curriculum from one ``curriculum`` group node (also used by the demo)."""
    from ahc.curriculum.elo import EloCurriculum
    from ahc.curriculum.grid import GridCurriculum
    from ahc.curriculum.uniform import UniformCurriculum

    name, dev = node.name, grid.device
    if name == "elo":
        return EloCurriculum(
            grid,
            k=node.k,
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
        )
    if name == "grid":
        return GridCurriculum(grid, increment=node.increment, rule=node.rule, seed=seed, device=dev)
    if name == "uniform":
        return UniformCurriculum(grid, seed=seed, device=dev)
    raise ConfigError(f"curriculum.name={name!r}: must be one of {', '.join(VELOCITY_CURRICULA)}")


def build_velocity_curriculum(
    cfg: DictConfig, device: str | torch.device | None = None, *, seed: int | None = None
) -> VelocityCurriculum:
    grid = build_grid(cfg, device)
    seed = stream_seed(cfg.seed if seed is None else seed, VELOCITY_STREAM)
    return velocity_curriculum_from(cfg.curriculum, grid, seed=seed)


def build_payload_curriculum(
    cfg: DictConfig, device: str | torch.device | None = None, *, seed: int | None = None
) -> PayloadCurriculum:
    from ahc.curriculum.payload import FixedPayload, NoPayload, StagedPayload

    p, dev = cfg.payload, resolve_device(device or cfg.get("device"))
    seed = stream_seed(cfg.seed if seed is None else seed, PAYLOAD_STREAM)
    if p.name == "staged":
        stages = [(list(s.ranges), list(s.weights)) for s in p.stages]
        a = p.advance
        return StagedPayload(
            stages,
            win_rate=a.win_rate,
            window=a.window,
            epsilon=a.epsilon,
            statistic=a.statistic,
            seed=seed,
            device=dev,
        )
    if p.name == "fixed":
        return FixedPayload(list(p.range), seed=seed, device=dev)
    if p.name == "none":
        return NoPayload(seed=seed, device=dev)
    raise ConfigError(f"payload.name={p.name!r}: must be one of {', '.join(PAYLOAD_CURRICULA)}")


def build_gate(cfg: DictConfig, num_envs: int = 0, device: str | torch.device | None = None) -> SuccessGate:
    from ahc.curriculum.gate import GateParams, SuccessGate

    return SuccessGate(GateParams.from_cfg(cfg), num_envs, device=resolve_device(device or cfg.get("device")))


def build_curricula(
    cfg: DictConfig, num_envs: int = 0, device: str | torch.device | None = None, *, seed: int | None = None
) -> Curricula:
    """The velocity curriculum, payload curriculum and success gate of a composed config.

    ``num_envs`` sizes the gate's segment accumulator (0: the gate's per-step reward and
    verdict functions only). ``device`` defaults to ``cfg.device`` (``auto``: cuda if present).
    Each stateful object gets its own generator, seeded from ``seed`` (default ``cfg.seed``; a
    data-parallel rank's own) and its stream.
    """
    dev = resolve_device(device or cfg.get("device"))
    return Curricula(
        velocity=build_velocity_curriculum(cfg, dev, seed=seed),
        payload=build_payload_curriculum(cfg, dev, seed=seed),
        gate=build_gate(cfg, num_envs, dev),
    )


# --- validation -------------------------------------------------------------------------------


def _fmt(value) -> str:
    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value)
    return repr(value).replace("'", "")


def _number_list(cfg: DictConfig, key: str, length: int | None = None) -> list[float]:
    v = get(cfg, key)
    ok = OmegaConf.is_list(v) and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
    if not ok or (length is not None and len(v) != length) or len(v) == 0:
        want = f"a list of {length} numbers" if length else "a non-empty list of numbers"
        raise ConfigError(f"{key}={_fmt(v)}: expected {want}")
    return [float(x) for x in v]


def _validate_commands(cfg: DictConfig) -> None:
    vx = interval(cfg, "commands.vx_limits")
    wz = interval(cfg, "commands.wz_limits")
    res = _number_list(cfg, "commands.resolution", 2)
    if not all(r > 0 for r in res):
        raise ConfigError(f"commands.resolution={_fmt(res)}: both entries must be > 0 (m/s, rad/s)")
    for key, (lo, hi), r, unit in (
        ("commands.vx_limits", vx, res[0], "m/s"),
        ("commands.wz_limits", wz, res[1], "rad/s"),
    ):
        try:
            cells_along(lo, hi, r)
        except ValueError:
            raise ConfigError(
                f"{key}=[{lo:g}, {hi:g}]: must span a whole number (>= 1) of {r:g} {unit} cells (commands.resolution)"
            ) from None
    interval(cfg, "commands.initial_vx", lo=vx[0], hi=vx[1])
    interval(cfg, "commands.initial_wz", lo=wz[0], hi=wz[1])
    interval(cfg, "commands.vy_range")
    c = cfg.commands
    inside_vx = centres_in(vx[0], vx[1], res[0], tuple(c.initial_vx))
    inside_wz = centres_in(wz[0], wz[1], res[1], tuple(c.initial_wz))
    if not inside_vx or not inside_wz:
        raise ConfigError(
            f"commands.initial_vx={_fmt(cfg.commands.initial_vx)}, commands.initial_wz={_fmt(cfg.commands.initial_wz)}: "
            "must contain the centre of at least one grid cell"
        )


def _validate_success(cfg: DictConfig) -> None:
    positive(cfg, "success.sigma_x")
    positive(cfg, "success.sigma_z")
    in_range(cfg, "success.gamma_v", 0.0, 1.0, open_lo=True)
    in_range(cfg, "success.gamma_w", 0.0, 1.0, open_lo=True)
    one_of(cfg, "success.rule", SUCCESS_RULES)
    for key in (
        "tracking_lin_vel",
        "tracking_ang_vel",
        "tracking_contacts_shaped_force",
        "tracking_contacts_shaped_vel",
    ):
        in_range(cfg, f"success.wtw.{key}", 0.0, 1.0)


def _validate_curriculum(cfg: DictConfig, prefix: str = "curriculum") -> None:
    name = one_of(cfg, f"{prefix}.name", VELOCITY_CURRICULA)
    if name == "elo":
        for key in ("k", "tau", "delta", "alpha", "beta"):
            positive(cfg, f"{prefix}.{key}")
        r = get(cfg, f"{prefix}.initial_rating")
        if isinstance(r, bool) or not isinstance(r, int | float) or not math.isfinite(r):
            raise ConfigError(f"{prefix}.initial_rating={_fmt(r)}: expected a finite number")
        one_of(cfg, f"{prefix}.new_task_rating", NEW_TASK_RATINGS)
        one_of(cfg, f"{prefix}.policy_score", POLICY_SCORES)
        one_of(cfg, f"{prefix}.participants", PARTICIPANTS)
    elif name == "grid":
        in_range(cfg, f"{prefix}.increment", 0.0, 1.0, open_lo=True)
        one_of(cfg, f"{prefix}.rule", GRID_RULES)


def _validate_payload(cfg: DictConfig) -> None:
    name = one_of(cfg, "payload.name", PAYLOAD_CURRICULA)
    if name == "fixed":
        interval(cfg, "payload.range", lo=0.0)
    if name != "staged":
        return
    stages = get(cfg, "payload.stages")
    if not OmegaConf.is_list(stages) or len(stages) == 0:
        raise ConfigError(f"payload.stages={_fmt(stages)}: expected a non-empty list of {{ranges, weights}}")
    for i in range(len(stages)):
        key = f"payload.stages.{i}"
        ranges = get(cfg, f"{key}.ranges")
        if not OmegaConf.is_list(ranges) or len(ranges) == 0:
            raise ConfigError(f"{key}.ranges={_fmt(ranges)}: expected a non-empty list of [low, high] kg")
        for j in range(len(ranges)):
            interval(cfg, f"{key}.ranges.{j}", lo=0.0)
        weights = _number_list(cfg, f"{key}.weights")
        if len(weights) != len(ranges):
            raise ConfigError(f"{key}.weights={_fmt(weights)}: expected one share per range ({len(ranges)})")
        if any(w < 0 for w in weights):
            raise ConfigError(f"{key}.weights={_fmt(weights)}: shares must be >= 0")
        if abs(sum(weights) - 1.0) > WEIGHT_SUM_TOL:
            raise ConfigError(
                f"{key}.weights={_fmt(weights)}: shares must sum to 1 (they sum to {sum(weights):g})"
            )
    in_range(cfg, "payload.advance.win_rate", 0.0, 1.0)
    one_of(cfg, "payload.advance.statistic", STAGE_STATISTICS)
    positive_int(cfg, "payload.advance.window")
    positive(cfg, "payload.advance.epsilon")


def _validate_gate(cfg: DictConfig) -> None:
    boolean(cfg, "gate.in_success")
    boolean(cfg, "gate.in_reward")
    non_negative(cfg, "gate.reward_weight")
    non_negative(cfg, "gate.lambda_x")
    non_negative(cfg, "gate.lambda_z")
    positive(cfg, "gate.epsilon")
    in_range(cfg, "gate.gamma_en", 0.0, 1.0, open_lo=True)
    positive(cfg, "gate.gravity")


def _validate_demo(cfg: DictConfig) -> None:
    if OmegaConf.select(cfg, "demo") is None:
        return
    for key in ("iterations", "envs_per_iteration", "rows"):
        positive_int(cfg, f"demo.{key}")
    in_range(cfg, "demo.mastered", 0.0, 1.0, open_lo=True, open_hi=True)
    in_range(cfg, "demo.final_fraction", 0.0, 1.0, open_lo=True)
    positive(cfg, "demo.vx_bin")
    _validate_curriculum(cfg, "demo.baseline")
    learner = "demo.learner"
    non_negative(cfg, f"{learner}.base_skill")
    for key in ("difficulty_vx", "difficulty_wz", "practice_scale", "learning_gain", "temperature"):
        positive(cfg, f"{learner}.{key}")
    non_negative(cfg, f"{learner}.payload_cost")
    in_range(cfg, f"{learner}.spill", 0.0, 1.0)
    in_range(cfg, f"{learner}.forgetting", 0.0, 1.0, open_hi=True)
    boolean(cfg, f"{learner}.informative_practice")
    get(cfg, "demo.out")


@register_validator
def validate_curriculum_config(cfg: DictConfig) -> None:
    """Every value of commands/success/curriculum/payload/gate (and demo, if composed)."""
    _validate_commands(cfg)
    _validate_success(cfg)
    _validate_curriculum(cfg)
    _validate_payload(cfg)
    _validate_gate(cfg)
    _validate_demo(cfg)
