"""The ``eval`` config group, the settings of ``ahc eval`` / ``ahc export``, as dataclasses
(Hydra's structured configs, in its ConfigStore), and the run's config.

:func:`run_config` is what ``ahc eval`` and ``ahc export`` start from: the config a run was
trained with (``RUN/.hydra/config.yaml``), with keys added to ``conf/`` since then at today's
defaults, and the command-line overrides on top.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, ListConfig, OmegaConf

from ahc import actuator_record
from ahc.config import (
    BadValue,
    check_keys,
    compose,
    config_error,
    derived_choice,
    get,
    in_range,
    non_negative,
    one_line,
    positive,
    positive_int,
    register_validator,
    seed_value,
    validate,
)
from ahc.errors import ConfigError, RunDirError

# Torch-free on purpose: validating a config (`ahc show`) imports no protocol code.
Protocol = Literal["max_speed", "tracking", "energy", "max_payload"]
PROTOCOLS = typing.get_args(Protocol)
GlBackend = Literal["auto", "egl", "osmesa", "glfw"]
GL_BACKENDS = typing.get_args(GlBackend)
AUTO = "auto"
# Command-line shorthands of `ahc eval` / `ahc export`.
ALIASES = {"checkpoint": "eval.checkpoint", "video": "eval.video.enabled"}

# H.264's largest frames (level 6.2, 8192 × 4320): wider or taller, no encoder takes them.
MAX_VIDEO_SIDE = 8192
# Random observations `ahc export` compares the exported files on: hundreds find a mismatch;
# past a million they only fill memory.
MAX_CHECK_SAMPLES = 1 << 20
# A protocol's trials: `auto` (eval.trials_cuda on CUDA, else trials_cpu) or a count; each
# protocol's default is eval.trials (EvalCfg checks them all).
Trials = int | str
SAME_TRIALS = "${..trials}"
# 1 kg steps from 0 to 60 kg: past where every policy fails (docs/design.md §9, "Grids with no ceiling").
CAPACITY_GRID = list(range(61))
# A payload grid (kg), numbers as written (0, not 0.0): `Any` items, since OmegaConf 2.3 holds no
# union in a list; __post_init__ checks them.
Masses = list[Any]


def _numbers(cfg, key: str, *, lo: float = -math.inf) -> list[float]:
    """A non-empty list of numbers, each >= lo."""
    v = get(cfg, key)
    if not isinstance(v, ListConfig | list) or len(v) == 0:
        raise config_error(cfg, f"{key}={v!r}: expected a non-empty list of numbers")
    out = []
    for x in v:
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(float(x)):
            raise config_error(cfg, f"{key}: {x!r} is not a number")
        if float(x) < lo:
            raise config_error(cfg, f"{key}: {float(x):g} must be >= {lo:g}")
        out.append(float(x))
    return out


def _trials(cfg, key: str) -> None:
    v = get(cfg, key)
    if v == AUTO or v == SAME_TRIALS:  # the default's interpolation is checked resolved (instantiate)
        return
    if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
        raise config_error(cfg, f"{key}={v!r}: must be a positive integer or {AUTO}")


def protocol_names(cfg: DictConfig) -> list[str]:
    """``eval.protocols`` as a list (a bare name counts as a list of one)."""
    return _protocol_names(get(cfg, "eval.protocols"), "eval.protocols")


def _protocol_names(v, key: str) -> list[str]:
    names = [v] if isinstance(v, str) else list(v) if isinstance(v, ListConfig | list) else None
    if names is None or not all(isinstance(n, str) for n in names):
        raise ConfigError(f"{key}={v!r}: expected a list of names from {', '.join(PROTOCOLS)}")
    return names


@dataclass
class TorqueLimitCfg:
    """A joint held at its torque limit, the paper's third failure mode (Table II's robot "stopped
    for protection"): a max_speed or max_payload trial fails when, before any fall, one joint was
    within tolerance of a reachable bound (Simulator.torque_bounds) for more than max_fraction of
    some window_s (docs/design.md §9, "Failure modes")."""

    window_s: float = 1.0  # s: max_speed's window, so one stance phase's torque peak is no protection stop
    # More than a trot's stance phases take of the window (duty factor ~0.5): a joint still limited
    # when its leg should swing; the datasheet torque is a peak rating.
    max_fraction: float = 0.5
    # Of the torque limit: far above a clamp's rounding, and it covers an envelope read at the
    # joint speed after the physics step, not during it.
    tolerance: float = 0.02

    def __post_init__(self) -> None:
        positive(self, "window_s")
        in_range(self, "max_fraction", 0.0, 1.0, open_hi=True)
        in_range(self, "tolerance", 0.0, 1.0, open_hi=True)


@dataclass
class MaxSpeedCfg:
    """Max forward velocity per payload (Fig 5 top): v_x^cmd ramps from vx_start to vx_stop at
    ramp_rate, then holds vx_stop for hold_s, never more than lead_mps ahead of the measured v_x;
    max_speed is the best window_s mean of the measured v_x before a fall (docs/design.md §9)."""

    trials: Trials = SAME_TRIALS
    # 1 kg steps, so that the paper's 21 kg (AHC) and 17 kg (WTW) are told apart; 61 × 100 trials
    # are one batch of 6100 envs on a GPU.
    payloads_kg: Masses = field(default_factory=lambda: list(CAPACITY_GRID))
    vx_start: float = 0.0  # m/s
    vx_stop: float = 4.0  # m/s: the top of the training command grid (commands.vx_limits)
    ramp_rate: float = 0.5  # m/s²: 8 s to 4 m/s, slow next to the policy's ~1 s speed response
    hold_s: float = 2.0  # s at vx_stop: time to reach the last commanded speed
    window_s: float = 1.0  # s: 2-4 gait cycles at 2-4 Hz, so one stride's surge does not count
    # m/s: one grid cell; without it the open-loop ramp commands 4 m/s to a robot that tops out at
    # 1.5 m/s under a load, and its fall would fail a payload carried at its top speed.
    lead_mps: float = 0.5

    def __post_init__(self) -> None:
        _numbers(self, "payloads_kg", lo=0.0)
        if not self.vx_stop > self.vx_start:
            raise BadValue(f"vx_stop={self.vx_stop:g}: must be > vx_start={self.vx_start:g}")
        rate = positive(self, "ramp_rate")
        hold = non_negative(self, "hold_s")
        window = positive(self, "window_s")
        positive(self, "lead_mps")
        if window > (self.vx_stop - self.vx_start) / rate + hold:
            raise BadValue(f"window_s={window:g}: longer than the ramp and hold together")


@dataclass
class SpeedGridCfg:
    """A protocol over a (v_x^cmd, payload) grid: a constant command from a standing start,
    measured over measure_s after settle_s."""

    trials: Trials = SAME_TRIALS
    vx_cmd: list[float] = MISSING  # m/s
    # Table I's stage edges, and 12 kg at 3 m/s, the paper's headline condition (§V-D).
    payloads_kg: Masses = field(default_factory=lambda: [0, 4, 8, 12, 16, 20])
    settle_s: float = 3.0  # s: the standing start and the velocity transient are over well before
    measure_s: float = 5.0  # s: 10-20 gait cycles
    lowest_speed: typing.ClassVar[float] = 0.0  # the slowest command the protocol can measure

    def __post_init__(self) -> None:
        _numbers(self, "vx_cmd", lo=self.lowest_speed)
        _numbers(self, "payloads_kg", lo=0.0)
        non_negative(self, "settle_s")
        positive(self, "measure_s")


@dataclass
class TrackingCfg(SpeedGridCfg):
    """Tracking RMSE (Eq 15), Fig 5 bottom."""

    vx_cmd: list[float] = field(default_factory=lambda: [0.5, 1.0, 1.5, 2.0, 2.5, 3.0])


@dataclass
class EnergyCfg(SpeedGridCfg):
    """Power (Eq 13) and cost of transport (Eq 14), Fig 6: CoT = ∫P dt / (m g d), m robot +
    payload (as in Eq 12), d = ∫ v_x dt in the base frame (a path length would count the trot's
    sway, a displacement shorten a curved path)."""

    # m/s: Fig 6's 1 and 2 m/s, and 3 m/s for the mean speed at 12 kg (§V-D's headline).
    vx_cmd: list[float] = field(default_factory=lambda: [1.0, 2.0, 3.0])
    lowest_speed: typing.ClassVar[float] = math.ulp(0.0)  # a cost of transport needs a distance


@dataclass
class MaxPayloadCfg:
    """Max payload capacity (Table II): a vx_cmd course of course_s; a trial fails when the robot
    falls, covers less than min_progress of the commanded distance after settle_s, or drifts
    sideways more than max_lateral_m (both in its own frame: a heading drift is a yaw-tracking
    error, not a failed carry)."""

    trials: Trials = SAME_TRIALS
    # max_speed's grid: the first study's 13-24 kg was finished at 24 kg by every run; from 0 kg so
    # that a policy weaker than the paper's is not below it either.
    payloads_kg: Masses = field(default_factory=lambda: list(CAPACITY_GRID))
    vx_cmd: float = 1.0  # m/s, the paper's command
    settle_s: float = 2.0  # s
    course_s: float = 12.0  # s: a 10 m course at the commanded speed
    min_progress: float = 0.5  # fraction of the commanded distance
    # "Severe" sideways drift (WTW's failure in §V): a fifth of the course, twice what a
    # quick-preset policy drifts walking it (docs/history.md, "Evaluation").
    max_lateral_m: float = 2.0

    def __post_init__(self) -> None:
        _numbers(self, "payloads_kg", lo=0.0)
        positive(self, "vx_cmd")
        settle = non_negative(self, "settle_s")
        course = positive(self, "course_s")
        if not course > settle:
            raise BadValue(f"course_s={course:g}: must be > settle_s={settle:g}")
        in_range(self, "min_progress", 0.0, 1.0)
        positive(self, "max_lateral_m")


@dataclass
class VideoCfg:
    """``video=true``: RUN/eval/video_*.mp4 of one robot at a constant command and payload, the
    camera tracking the trunk, command and measured speed on the frames (the `video` extra and
    offscreen OpenGL: the README's "Headless video")."""

    enabled: bool = False
    vx: float = 2.0  # m/s
    payload_kg: float = 10.0
    seconds: float = 8.0
    fps: int = 25  # frames per second; at most the control rate (a frame every k steps)
    width: int = 640  # pixels, even (H.264 with 4:2:0 chroma)
    height: int = 480
    # The tracking camera: distance (m) from the trunk, azimuth (degrees from the robot's initial
    # heading: 180 looks at its back, 90 at its left side) and elevation (degrees).
    distance: float = 2.0
    azimuth: float = 135.0
    elevation: float = -20.0
    font_size: int = 18  # pixels
    # Floor lines every grid_m within grid_extent_m of the robot: the plain floor shows no motion.
    grid_m: float = 0.5
    grid_extent_m: float = 6.0
    # The camera's headlight (0-1 per RGB channel): the model's own light hangs above the origin.
    headlight_ambient: float = 0.4
    headlight_diffuse: float = 0.7
    speed_window_s: float = (
        0.5  # the measured speed shown: its mean over this window (a trot surges each step)
    )
    gl: Annotated[str, GlBackend] = (
        "auto"  # MuJoCo's OpenGL backend where MUJOCO_GL is unset: glfw with a DISPLAY, else egl
    )
    poster: bool = True  # also the middle frame as video_*.png (quick to check)

    def __post_init__(self) -> None:
        non_negative(self, "payload_kg")
        positive(self, "seconds")
        positive_int(self, "fps")
        for key in ("width", "height"):
            n = positive_int(self, key)
            if n % 2:
                raise BadValue(f"{key}={n}: must be even (H.264 4:2:0)")
            if n > MAX_VIDEO_SIDE:
                raise BadValue(f"{key}={n}: at most {MAX_VIDEO_SIDE} (H.264's largest frames, level 6.2)")
        positive(self, "distance")
        in_range(self, "elevation", -90.0, 90.0)
        if positive_int(self, "font_size") > self.height:
            raise BadValue(f"font_size={self.font_size}: taller than the frame (eval.video.height)")
        grid = positive(self, "grid_m")
        extent = positive(self, "grid_extent_m")
        if extent < grid:
            raise BadValue(f"grid_extent_m={extent:g}: must be >= grid_m={grid:g}")
        in_range(self, "headlight_ambient", 0.0, 1.0)
        in_range(self, "headlight_diffuse", 0.0, 1.0)
        positive(self, "speed_window_s")


@dataclass
class ExportCfg:
    """``ahc export RUN``: RUN/export/policy.pt (TorchScript), policy.onnx (with the `onnx` package:
    the `export` extra) and deploy.json, each reloaded and checked against the in-process policy
    on random histories before the export reports success."""

    onnx_opset: int = 18  # policy.onnx's opset (18: onnxruntime ≥ 1.14, TensorRT ≥ 8.6)
    check_samples: int = 256  # random histories of the self-check
    # Max |difference| between an exported file's actions and the in-process policy's: float32
    # rounding of the same ops in another order stays near 1e-6.
    check_tolerance: float = 1.0e-4

    def __post_init__(self) -> None:
        positive_int(self, "onnx_opset")
        if positive_int(self, "check_samples") > MAX_CHECK_SAMPLES:
            raise BadValue(
                f"check_samples={self.check_samples}: at most {MAX_CHECK_SAMPLES} (the comparison of "
                "the exported policy with the network needs hundreds)"
            )
        positive(self, "check_tolerance")


@dataclass
class EvalCfg:
    """The protocols of ``ahc eval RUN`` (paper §IV-B metrics, §V: Figs 5-6, Table II), composed
    with the run's own config and the command line; each runs its conditions × trials as one batch
    of envs with the deterministic policy, v_y = ω_z = 0 and the nominal behaviour command, a fall
    ending a trial's measurement (docs/design.md §9). Results: RUN/eval/*.csv and eval.json."""

    # In this order; [] with video.enabled=true renders only the video (a bare name: a list of one).
    protocols: Any = field(default_factory=lambda: list(PROTOCOLS))
    # latest (checkpoints/latest.pt, or RUN/policy.pt in a run without checkpoints/), policy
    # (RUN/policy.pt), an iteration number or a file name in RUN/checkpoints/ (`checkpoint=`).
    checkpoint: int | str = "latest"
    # Per condition; auto: trials_cuda on CUDA, else trials_cpu. The paper averages 100; trials
    # differ by initial state and sensor noise only, so on a CPU 16 are for the fall rates
    # (docs/history.md, "Evaluation").
    trials: Trials = AUTO
    trials_cuda: int = 100
    trials_cpu: int = 16
    seed: int = 0  # of the trial randomness (initial states, observation noise, randomisation when on)
    # The heaviest payload (kg) an eval setting may name, a typo guard: training's answer to
    # robot.payload.max_mass (30 kg), but the capacity grids go past where every policy fails;
    # 80 kg is above the grids' 60, over 5 robots, more than the payload box holds of osmium (76 kg).
    payload_limit_kg: float = 80.0
    # What differs between trials (with all four false, every trial of a condition is identical).
    # Training's domain randomisation; false: nominal values (mid-range friction and damping,
    # factors 1, no CoM offset).
    domain_randomization: bool = False
    pushes: bool = False  # training's random pushes; false: none
    init_noise: bool = True  # training's initial-state noise: what makes two trials of a condition differ
    observation_noise: bool = True  # training's observation noise (env.observation.noise)
    torque_limit: TorqueLimitCfg = field(default_factory=TorqueLimitCfg)
    max_speed: MaxSpeedCfg = field(default_factory=MaxSpeedCfg)
    tracking: TrackingCfg = field(default_factory=TrackingCfg)
    energy: EnergyCfg = field(default_factory=EnergyCfg)
    max_payload: MaxPayloadCfg = field(default_factory=MaxPayloadCfg)
    video: VideoCfg = field(default_factory=VideoCfg)
    export: ExportCfg = field(default_factory=ExportCfg)

    def __post_init__(self) -> None:
        names = _protocol_names(self.protocols, "eval.protocols")
        unknown = [n for n in names if n not in PROTOCOLS]
        if unknown:
            raise BadValue(f"protocols: unknown protocol {unknown[0]!r}; known: {', '.join(PROTOCOLS)}")
        if len(set(names)) != len(names):
            raise BadValue(f"protocols={names}: a protocol is named twice")
        ck = self.checkpoint
        if isinstance(ck, bool) or not (
            isinstance(ck, int) and ck >= 0 or isinstance(ck, str) and ck.strip()
        ):
            raise BadValue(f"checkpoint={ck!r}: expected latest, policy, an iteration number or a file name")
        if isinstance(ck, str) and ("/" in ck or "\\" in ck):
            raise BadValue(f"checkpoint={ck!r}: a file name inside RUN/checkpoints/, not a path")
        _trials(self, "trials")
        for protocol in PROTOCOLS:  # each defaults to eval.trials, so checked after it
            _trials(self, f"{protocol}.trials")
        positive_int(self, "trials_cuda")
        positive_int(self, "trials_cpu")
        seed_value(self, "seed")
        limit = positive(self, "payload_limit_kg")
        if not names and not self.video.enabled:
            raise ConfigError("eval.protocols=[]: nothing to do (name a protocol or set video=true)")
        for key in PAYLOAD_KEYS:  # none above the limit (its comment says why)
            v = get(self, key)
            heaviest = max(float(x) for x in v) if isinstance(v, list) else float(v)
            if heaviest > limit:
                raise ConfigError(
                    f"eval.{key}: {heaviest:g} kg is above eval.payload_limit_kg={limit:g} kg "
                    "(ahc/eval/config.py, EvalCfg, says why)"
                )


# Where the evaluation names payload masses (kg), all under payload_limit_kg.
PAYLOAD_KEYS = (
    "max_speed.payloads_kg",
    "tracking.payloads_kg",
    "energy.payloads_kg",
    "max_payload.payloads_kg",
    "video.payload_kg",
)

ConfigStore.instance().store(group="eval", name="default", node=EvalCfg)


@register_validator
def validate_eval(cfg: DictConfig) -> None:
    """The video's rule across groups: no more frames than control steps (sim.dt × sim.decimation)."""
    if "eval" not in cfg:
        return
    fps = positive_int(cfg, "eval.video.fps")
    rate_hz = 1.0 / (positive(cfg, "sim.dt") * positive_int(cfg, "sim.decimation"))
    if fps > rate_hz + 1e-9:
        raise ConfigError(f"eval.video.fps={fps}: at most the control rate, {rate_hz:g} Hz")


def resolve_trials(value, cfg: DictConfig, device_type: str) -> int:
    """``auto`` → trials_cuda on CUDA, trials_cpu elsewhere."""
    if value == AUTO:
        return int(cfg.eval.trials_cuda if device_type == "cuda" else cfg.eval.trials_cpu)
    return int(value)


# ---------------------------------------------------------------- the run's config


def expand_aliases(overrides: Sequence[str]) -> list[str]:
    """``checkpoint=N`` → ``eval.checkpoint=N``, ``video=true`` → ``eval.video.enabled=true``."""
    out = []
    for o in overrides:
        key, sep, value = o.partition("=")
        out.append(f"{ALIASES[key]}={value}" if sep and key in ALIASES else o)
    return out


def _saved_choices(run) -> list[str]:
    """The group choices the run was composed with (Hydra's runtime.choices), e.g. sim=warp."""
    path = run.hydra / "hydra.yaml"
    if not path.is_file():
        return []
    try:
        choices = OmegaConf.select(OmegaConf.load(path), "hydra.runtime.choices", default=None) or {}
    except Exception:
        raise RunDirError(f"{path}: unreadable") from None
    return [
        f"{g}={o}"
        for g, o in choices.items()
        if not str(g).startswith("hydra") and not derived_choice(g) and o is not None
    ]


def run_config(run, overrides: Sequence[str] = ()) -> DictConfig:
    """The run's saved config, keys new to ``conf/`` at today's defaults, then ``overrides``.

    A group override (``sim=warp``) replaces the whole group; a key override changes one value;
    both are parsed by Hydra (so ``eval.protocols=[tracking]`` means what it means in training).
    """
    run.require()
    saved_path = run.hydra / "config.yaml"
    if not saved_path.is_file():
        raise RunDirError(f"{run.root}: no .hydra/config.yaml (not a run folder of ahc train)")
    try:
        saved = typing.cast(DictConfig, OmegaConf.load(saved_path))
    except Exception as exc:
        raise RunDirError(f"{saved_path}: unreadable ({one_line(exc)})") from None
    choices = _saved_choices(run)
    user = expand_aliases(overrides)
    base = compose(choices, check=False)
    _drop_unknown(saved, base)
    cfg = typing.cast(DictConfig, OmegaConf.merge(_unstruct(base), saved))
    keys = _override_keys(user) if user else []
    if user:
        fresh = compose([*choices, *user], check=False)
        check_keys(fresh, [*choices, *user])
        for key, delete in keys:
            _apply(cfg, fresh, key, delete)
    cfg = validate(cfg)
    explicit = any(key in ("actuator", "actuator.path") for key, _ in keys)
    actuator_record.check(run.root, cfg.actuator, explicit=explicit)
    return cfg


def _drop_unknown(saved: DictConfig, base: DictConfig) -> None:
    """Remove from ``saved`` the keys that a typed group of ``base`` lacks (a key of an older
    ``conf/``, since removed): a dataclass refuses them, and nothing reads them."""
    typed = dataclasses.is_dataclass(OmegaConf.get_type(base))
    for key in list(saved.keys()):
        if key not in base:
            if typed:
                del saved[key]
            continue
        child, mine = base._get_node(key), saved._get_node(key)
        if isinstance(child, DictConfig) and isinstance(mine, DictConfig) and not child._is_none():
            if not mine._is_none() and not mine._is_missing() and not child._is_missing():
                _drop_unknown(mine, child)


def _unstruct(cfg: DictConfig) -> DictConfig:
    OmegaConf.set_struct(cfg, False)
    return cfg


def _override_keys(overrides: Sequence[str]) -> list[tuple[str, bool]]:
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        parsed = OverridesParser.create().parse_overrides(list(overrides))
    except Exception as exc:
        raise ConfigError(one_line(exc)) from None
    out = []
    for o in parsed:
        if o.is_sweep_override():
            raise ConfigError(f"{o.input_line}: ahc eval takes one value per key (no sweeps)")
        key = o.key_or_group.replace("/", ".")
        if key.startswith("hydra"):
            raise ConfigError(f"{o.input_line}: hydra settings do not apply to ahc eval")
        out.append((key, o.is_delete()))
    return out


def _apply(cfg: DictConfig, fresh: DictConfig, key: str, delete: bool) -> None:
    if delete:
        parent, _, leaf = key.rpartition(".")
        node = OmegaConf.select(cfg, parent) if parent else cfg
        if isinstance(node, DictConfig) and leaf in node:
            del node[leaf]
        return
    missing = object()
    value = OmegaConf.select(fresh, key, default=missing)
    if value is missing:
        raise ConfigError(f"{key}: not a key or group of the run's config")
    # A whole node (a group choice such as sim=warp) replaces the run's node; a value one key.
    OmegaConf.update(cfg, key, value, merge=False, force_add=True)
