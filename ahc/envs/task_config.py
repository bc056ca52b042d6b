"""The task's config group, ``env`` (read by :mod:`ahc.envs.task`), as a dataclass (Hydra's
structured configs, in its ConfigStore): Go2 gait-conditioned velocity tracking on flat ground,
Walk-These-Ways style (paper §III-D; docs/design.md §7). Values follow WTW's Go1 config (go1_gym,
ref [32]) unless a comment says why they differ.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

from hydra.core.config_store import ConfigStore

from ahc.config import (
    BadValue,
    get,
    in_range,
    interval,
    non_negative,
    positive,
    positive_int,
    unbounded,
)
from ahc.envs.observations import BEHAVIOUR_KEYS
from ahc.envs.rewards import TERMS, Combination

# An action clip at infinity clips nothing, a speed limit at infinity ends no episode: both mean
# "off" (every other number of env must be finite: ahc.config.validate_numbers).
unbounded("env.action.clip", "env.termination.max_base_speed", "env.termination.max_joint_speed")


def _pair(low: float, high: float):
    return field(default_factory=lambda: [low, high])


@dataclass
class ActionCfg:
    scale: float = 0.25  # joint targets = default pose + scale · action (WTW: 0.25 rad per unit)
    hip_scale_factor: float = 0.5  # WTW halves the hip (abduction) scale: lateral joints need less range
    clip: float = 10.0

    def __post_init__(self) -> None:
        positive(self, "scale")
        positive(self, "hip_scale_factor")
        positive(self, "clip")


@dataclass
class GaitCfg:
    """A trot: diagonal pairs half a cycle apart, stance half the cycle (WTW's trot command)."""

    trot_offset: float = 0.5
    duration: float = 0.5
    kappa: float = 0.07  # κ of the contact-schedule smoothing (WTW kappa_gait_probs)

    def __post_init__(self) -> None:
        in_range(self, "trot_offset", 0.0, 1.0)
        in_range(self, "duration", 0.0, 1.0, open_lo=True, open_hi=True)
        positive(self, "kappa")


@dataclass
class BehaviourCfg:
    """The behaviour command b (paper §III-D), uniform in these ranges per segment; ``nominal`` is
    what evaluation uses, in the order of the fields above it (ahc.envs.observations.BEHAVIOUR_KEYS)."""

    # Offset from the nominal trunk height (m): narrower than WTW's [-0.25, 0.15], since a Go2
    # under 10+ kg cannot crouch 25 cm and still trot.
    body_height: list[float] = _pair(-0.05, 0.05)
    step_frequency: list[float] = _pair(2.0, 4.0)  # Hz (WTW)
    pitch: list[float] = _pair(-0.2, 0.2)  # rad; half of WTW's ±0.4, for the same payload reason
    roll: list[float] = _pair(0.0, 0.0)  # rad (WTW keeps roll at 0)
    swing_height: list[float] = _pair(0.05, 0.15)  # m; WTW's 0.35 m ceiling is above a loaded Go2's reach
    stance_length: list[float] = _pair(0.35, 0.45)  # m (WTW)
    stance_width: list[float] = _pair(0.20, 0.35)  # m; the Go2's hips are 0.19 m apart (WTW: [0.10, 0.45])
    nominal: list[float] = field(default_factory=lambda: [0.0, 3.0, 0.0, 0.0, 0.08, 0.40, 0.25])

    def __post_init__(self) -> None:
        for key in BEHAVIOUR_KEYS:
            interval(self, key)
        if len(self.nominal) != len(BEHAVIOUR_KEYS):
            raise BadValue(f"nominal: expected {len(BEHAVIOUR_KEYS)} values ({', '.join(BEHAVIOUR_KEYS)})")
        interval(self, "step_frequency", lo=1e-6)


@dataclass
class ObservationScalesCfg:
    """Scales applied before the history (WTW obs_scales)."""

    lin_vel: float = 2.0
    ang_vel: float = 0.25
    dof_pos: float = 1.0
    dof_vel: float = 0.05
    body_height: float = 2.0
    step_frequency: float = 0.3
    pitch: float = 0.3
    roll: float = 0.3
    swing_height: float = 3.0
    stance_length: float = 1.0
    stance_width: float = 1.0


@dataclass
class ObservationNoiseCfg:
    """Uniform noise amplitude per component, times ``level`` (WTW noise_scales)."""

    level: float = 1.0
    gravity: float = 0.05
    dof_pos: float = 0.01
    dof_vel: float = 1.5

    def __post_init__(self) -> None:
        non_negative(self, "level")


@dataclass
class ObservationCfg:
    scales: ObservationScalesCfg = field(default_factory=ObservationScalesCfg)
    noise: ObservationNoiseCfg = field(default_factory=ObservationNoiseCfg)


def _reward_scales() -> dict[str, float]:
    return {
        "tracking_lin_vel": 1.0,
        "tracking_ang_vel": 0.5,
        "lin_vel_z": -0.02,
        "ang_vel_xy": -0.001,
        "orientation_control": -5.0,
        "torques": -0.0001,
        "dof_vel": -0.0001,
        "dof_acc": -2.5e-7,
        "collision": -5.0,
        "action_rate": -0.01,
        "action_smoothness_2": -0.1,
        "tracking_contacts_shaped_force": 4.0,
        "tracking_contacts_shaped_vel": 4.0,
        "base_height": -10.0,
        "feet_slip": -0.04,
        "dof_pos_limits": -10.0,
        "raibert_heuristic": -10.0,
        "feet_clearance": -30.0,
    }


@dataclass
class RewardsCfg:
    tracking_sigma: float = 0.25  # tracking kernels: exp(-err² / σ) (WTW tracking_sigma)
    gait_force_sigma: float = 100.0  # gait-tracking kernels (WTW gait_force_sigma, gait_vel_sigma)
    gait_vel_sigma: float = 10.0
    # ji22 (WTW's, Ji et al. 2022): r = r_pos · exp(r_neg / σ_neg), penalties scale the reward
    # down instead of making it negative, so falling early never pays; clip: max(Σ terms, 0)
    # (legged_gym's only_positive_rewards); sum: the plain sum.
    combine: Annotated[str, Combination] = "ji22"
    sigma_neg: float = 0.02
    soft_dof_pos_limit: float = 0.9  # joint limits soften at this fraction of the range (legged_gym)
    # Foot contact counts above this normal force (N); legs collide above collision_force.
    contact_force: float = 1.0
    collision_force: float = 0.1
    # Per term (ahc.envs.rewards.TERMS), times the control dt as in legged_gym; 0 disables one.
    # r_en (Eq 12) is added with gate.reward_weight when gate.in_reward is true.
    scales: dict[str, float] = field(default_factory=_reward_scales)

    def __post_init__(self) -> None:
        for key in ("tracking_sigma", "gait_force_sigma", "gait_vel_sigma", "sigma_neg"):
            positive(self, key)
        in_range(self, "soft_dof_pos_limit", 0.0, 1.0, open_lo=True)
        unknown = set(get(self, "scales")) - set(TERMS)
        if unknown:
            raise BadValue(f"scales: unknown term(s) {', '.join(sorted(unknown))}; known: {', '.join(TERMS)}")


@dataclass
class TerminationCfg:
    """A fall: trunk contact with the ground, the trunk below a height or tilted past an angle; a
    physics blow-up: a non-finite state or a speed no Go2 reaches (it resets that env only)."""

    trunk_contact: bool = True
    min_base_height: float = 0.12  # m
    max_tilt: float = 1.0  # rad from upright (57°): well past any recoverable trot posture
    max_base_speed: float = 20.0  # m/s
    max_joint_speed: float = 100.0  # rad/s

    def __post_init__(self) -> None:
        positive(self, "min_base_height")
        in_range(self, "max_tilt", 0.0, 3.1416, open_lo=True)
        positive(self, "max_base_speed")
        positive(self, "max_joint_speed")


@dataclass
class RandomizeCfg:
    """Domain randomisation, uniform in each range, resampled at every reset."""

    friction: list[float] = _pair(0.3, 1.5)  # WTW-like range, kept above ice; z_p[0]
    contact_damping: list[float] = _pair(
        0.5, 1.0
    )  # solref damping ratio, < 1 bounces (restitution proxy); z_p[1]
    kp_factor: list[float] = _pair(0.9, 1.1)
    kd_factor: list[float] = _pair(0.9, 1.1)
    motor_strength: list[float] = _pair(0.9, 1.1)
    # Payload centre-of-mass offset from the payload box centre, ± per axis (m).
    payload_com: list[float] = field(default_factory=lambda: [0.05, 0.05, 0.02])
    push_interval_s: float = 15.0  # every so often, a random planar base velocity up to push_max_vel
    push_max_vel: float = 0.5
    init_joint_noise: float = 0.1  # initial joint offsets (rad)
    init_base_vel: float = 0.2  # initial planar base velocity (m/s)
    init_random_yaw: bool = True  # a random heading

    def __post_init__(self) -> None:
        interval(self, "friction", lo=1e-6)
        interval(self, "contact_damping", lo=1e-6)
        for key in ("kp_factor", "kd_factor", "motor_strength"):
            interval(self, key, lo=0.0)
        com = self.payload_com
        if len(com) != 3 or any(float(c) < 0 for c in com):
            raise BadValue(f"payload_com={list(com)!r}: expected 3 non-negative half-ranges (m)")
        positive(self, "push_interval_s")
        for key in ("push_max_vel", "init_joint_noise", "init_base_vel"):
            non_negative(self, key)


@dataclass
class EnvCfg:
    num_envs: int = 1024  # in all, over every rank
    episode_length_s: float = 20.0  # 20 s episodes, commands resampled every 10 s: two matchups
    resample_s: float = 10.0
    # Policy input: the last H per-step observations (0.6 s at 50 Hz: one full gait cycle at the
    # slowest commanded step frequency).
    history: int = 30
    # Start envs at random points of their first episode, so that resets (and matchups) spread
    # over iterations instead of arriving in one wave (as legged_gym).
    random_initial_episode_time: bool = True
    # torch.compile the step's arithmetic (everything but physics and the random draws, which stay
    # outside in their order) into a few fused kernels: on in experiment=paper (docs/benchmarks.md,
    # "Raw physics and collection"; benchmarks/profile_step.py counts the ops left); rounds
    # differently (~1e-6 relative), and a process's first step pays the compile.
    compile: bool = False
    action: ActionCfg = field(default_factory=ActionCfg)
    gait: GaitCfg = field(default_factory=GaitCfg)
    behaviour: BehaviourCfg = field(default_factory=BehaviourCfg)
    base_height_target: float = 0.30  # the trunk height (m) body_height is relative to: the Go2's trot height
    observation: ObservationCfg = field(default_factory=ObservationCfg)
    rewards: RewardsCfg = field(default_factory=RewardsCfg)
    termination: TerminationCfg = field(default_factory=TerminationCfg)
    randomize: RandomizeCfg = field(default_factory=RandomizeCfg)

    def __post_init__(self) -> None:
        positive_int(self, "num_envs")
        positive(self, "episode_length_s")
        positive(self, "resample_s")
        positive_int(self, "history")
        positive(self, "base_height_target")


ConfigStore.instance().store(group="env", name="velocity", node=EnvCfg)
