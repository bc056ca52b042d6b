"""Validator of the task's config section (`env`), read by :mod:`ahc.envs.task`."""

from __future__ import annotations

from omegaconf import DictConfig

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
    unbounded,
)
from ahc.envs.observations import BEHAVIOUR_KEYS
from ahc.envs.rewards import COMBINATIONS, TERMS
from ahc.errors import ConfigError

# An action clip at infinity clips nothing, a speed limit at infinity ends no episode: both mean
# "off" (every other number of env must be finite: ahc.config.validate_numbers).
unbounded("env.action.clip", "env.termination.max_base_speed", "env.termination.max_joint_speed")


@register_validator
def validate_env(cfg: DictConfig) -> None:
    if "env" not in cfg:
        return
    positive_int(cfg, "env.num_envs")
    boolean(cfg, "env.compile")
    positive(cfg, "env.episode_length_s")
    positive(cfg, "env.resample_s")
    positive_int(cfg, "env.history")
    positive(cfg, "env.action.scale")
    positive(cfg, "env.action.hip_scale_factor")
    positive(cfg, "env.action.clip")
    in_range(cfg, "env.gait.trot_offset", 0.0, 1.0)
    in_range(cfg, "env.gait.duration", 0.0, 1.0, open_lo=True, open_hi=True)
    positive(cfg, "env.gait.kappa")
    for key in BEHAVIOUR_KEYS:
        interval(cfg, f"env.behaviour.{key}")
    nominal = get(cfg, "env.behaviour.nominal")
    if len(nominal) != len(BEHAVIOUR_KEYS):
        raise ConfigError(
            f"env.behaviour.nominal: expected {len(BEHAVIOUR_KEYS)} values ({', '.join(BEHAVIOUR_KEYS)})"
        )
    interval(cfg, "env.behaviour.step_frequency", lo=1e-6)
    positive(cfg, "env.base_height_target")
    non_negative(cfg, "env.observation.noise.level")
    for key in ("tracking_sigma", "gait_force_sigma", "gait_vel_sigma", "sigma_neg"):
        positive(cfg, f"env.rewards.{key}")
    one_of(cfg, "env.rewards.combine", COMBINATIONS)
    in_range(cfg, "env.rewards.soft_dof_pos_limit", 0.0, 1.0, open_lo=True)
    unknown = set(get(cfg, "env.rewards.scales")) - set(TERMS)
    if unknown:
        raise ConfigError(
            f"env.rewards.scales: unknown term(s) {', '.join(sorted(unknown))}; known: {', '.join(TERMS)}"
        )
    positive(cfg, "env.termination.min_base_height")
    in_range(cfg, "env.termination.max_tilt", 0.0, 3.1416, open_lo=True)
    positive(cfg, "env.termination.max_base_speed")
    positive(cfg, "env.termination.max_joint_speed")
    r = "env.randomize"
    interval(cfg, f"{r}.friction", lo=1e-6)
    interval(cfg, f"{r}.contact_damping", lo=1e-6)
    for key in ("kp_factor", "kd_factor", "motor_strength"):
        interval(cfg, f"{r}.{key}", lo=0.0)
    com = get(cfg, f"{r}.payload_com")
    if len(com) != 3 or any(float(c) < 0 for c in com):
        raise ConfigError(f"{r}.payload_com={list(com)!r}: expected 3 non-negative half-ranges (m)")
    positive(cfg, f"{r}.push_interval_s")
    for key in ("push_max_vel", "init_joint_noise", "init_base_vel"):
        non_negative(cfg, f"{r}.{key}")
