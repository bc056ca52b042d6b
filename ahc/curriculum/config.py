"""Validators of the curriculum layer's config groups (registered with ahc.config.register_validator).

``commands`` (the command grid), ``success``, ``curriculum``, ``payload``, ``gate`` (and ``demo``
when present) are checked when the config is composed, so a bad value is one
:class:`~ahc.errors.ConfigError` line naming the key, the value and what was expected. Imports
neither torch nor any curriculum: names and limits come from :mod:`ahc.curriculum.options`.
"""

from __future__ import annotations

import math

from omegaconf import DictConfig, OmegaConf

from ahc.config import (
    boolean,
    get,
    in_range,
    interval,
    non_negative,
    non_negative_int,
    one_of,
    positive,
    positive_int,
    register_validator,
)
from ahc.curriculum.options import (
    ENERGY_STATISTICS,
    GRID_RULES,
    NEW_TASK_RATINGS,
    PARTICIPANTS,
    PAYLOAD_CURRICULA,
    POLICY_SCORES,
    STAGE_STATISTICS,
    SUCCESS_RULES,
    THRESHOLD_RULES,
    VELOCITY_CURRICULA,
    cells_along,
    centres_in,
)
from ahc.errors import ConfigError

# Stage shares are written as decimals (1/3 → 0.333333333333); this absorbs that rounding and
# nothing a user would mean as a different mixture.
WEIGHT_SUM_TOL = 1e-6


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
        if get(cfg, f"{prefix}.k") != "auto":
            positive(cfg, f"{prefix}.k")
        for key in ("tau", "delta", "alpha", "beta", "loop_gain", "gain_margin"):
            positive(cfg, f"{prefix}.{key}")
        every = get(cfg, f"{prefix}.update_every")
        if every != "segment":
            if isinstance(every, bool) or not isinstance(every, int) or every < 1:
                raise ConfigError(
                    f"{prefix}.update_every={_fmt(every)}: must be `segment` or an integer >= 1"
                )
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
    positive(cfg, "gate.gravity")
    one_of(cfg, "gate.statistic", ENERGY_STATISTICS)
    one_of(cfg, "gate.threshold", THRESHOLD_RULES)
    bands = _number_list(cfg, "gate.bands")
    if bands[0] != 0.0 or any(b <= a for a, b in zip(bands, bands[1:], strict=False)):
        raise ConfigError(f"gate.bands={_fmt(bands)}: lower edges (m/s) from 0, increasing")
    gamma = get(cfg, "gate.gamma_en")
    if OmegaConf.is_list(gamma):
        values = _number_list(cfg, "gate.gamma_en", len(bands))
        if not all(0.0 < v <= 1.0 for v in values):
            raise ConfigError(f"gate.gamma_en={_fmt(values)}: every value must be in (0, 1]")
    else:
        in_range(cfg, "gate.gamma_en", 0.0, 1.0, open_lo=True)
    in_range(cfg, "gate.reject_share", 0.0, 1.0, open_lo=True, open_hi=True)
    positive_int(cfg, "gate.follow.segments")
    non_negative_int(cfg, "gate.follow.min_segments")
    positive_int(cfg, "gate.follow.bins")
    non_negative_int(cfg, "gate.log_segments")


def _validate_demo(cfg: DictConfig) -> None:
    if OmegaConf.select(cfg, "demo") is None:
        return
    for key in ("iterations", "envs_per_iteration", "rows"):
        positive_int(cfg, f"demo.{key}")
    if get(cfg, "demo.settle_delay") != "segment":
        non_negative_int(cfg, "demo.settle_delay")
    in_range(cfg, "demo.mastered", 0.0, 1.0, open_lo=True, open_hi=True)
    in_range(cfg, "demo.gate_share", 0.0, 1.0, open_hi=True)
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
