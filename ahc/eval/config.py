"""The ``eval`` config group (``conf/eval/default.yaml``): its validator and the run's config.

:func:`run_config` is what ``ahc eval`` and ``ahc export`` start from: the config a run was
trained with (``RUN/.hydra/config.yaml``), with keys added to ``conf/`` since then at today's
defaults, and the command-line overrides on top.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

from omegaconf import DictConfig, ListConfig, OmegaConf

from ahc.config import (
    boolean,
    check_keys,
    compose,
    get,
    in_range,
    non_negative,
    one_line,
    one_of,
    positive,
    positive_int,
    register_validator,
    seed_value,
    validate,
)
from ahc.errors import ConfigError, RunDirError

# Torch-free on purpose: validating a config (`ahc show`) imports no protocol code.
PROTOCOLS = ("max_speed", "tracking", "energy", "max_payload")
GL_BACKENDS = ("auto", "egl", "osmesa", "glfw")
AUTO = "auto"
# Command-line shorthands of `ahc eval` / `ahc export`.
ALIASES = {"checkpoint": "eval.checkpoint", "video": "eval.video.enabled"}

# H.264's largest frames (level 6.2, 8192 × 4320): wider or taller, no encoder takes them.
MAX_VIDEO_SIDE = 8192
# Random observations `ahc export` compares the exported files on: hundreds find a mismatch;
# past a million they only fill memory.
MAX_CHECK_SAMPLES = 1 << 20


def _number(cfg: DictConfig, key: str) -> float:
    v = get(cfg, key)
    if isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(float(v)):
        raise ConfigError(f"{key}={v!r}: expected a number")
    return float(v)


def _numbers(cfg: DictConfig, key: str, *, lo: float = -math.inf) -> list[float]:
    """A non-empty list of numbers, each >= lo."""
    v = get(cfg, key)
    if not isinstance(v, ListConfig | list) or len(v) == 0:
        raise ConfigError(f"{key}={v!r}: expected a non-empty list of numbers")
    out = []
    for x in v:
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(float(x)):
            raise ConfigError(f"{key}: {x!r} is not a number")
        if float(x) < lo:
            raise ConfigError(f"{key}: {float(x):g} must be >= {lo:g}")
        out.append(float(x))
    return out


def _trials(cfg: DictConfig, key: str) -> None:
    v = get(cfg, key)
    if v == AUTO:
        return
    if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
        raise ConfigError(f"{key}={v!r}: must be a positive integer or {AUTO}")


def protocol_names(cfg: DictConfig) -> list[str]:
    """``eval.protocols`` as a list (a bare name counts as a list of one)."""
    v = get(cfg, "eval.protocols")
    names = [v] if isinstance(v, str) else list(v) if isinstance(v, ListConfig | list) else None
    if names is None or not all(isinstance(n, str) for n in names):
        raise ConfigError(f"eval.protocols={v!r}: expected a list of names from {', '.join(PROTOCOLS)}")
    return names


@register_validator
def validate_eval(cfg: DictConfig) -> None:
    if "eval" not in cfg:
        return
    names = protocol_names(cfg)
    unknown = [n for n in names if n not in PROTOCOLS]
    if unknown:
        raise ConfigError(f"eval.protocols: unknown protocol {unknown[0]!r}; known: {', '.join(PROTOCOLS)}")
    if len(set(names)) != len(names):
        raise ConfigError(f"eval.protocols={names}: a protocol is named twice")
    ck = get(cfg, "eval.checkpoint")
    if isinstance(ck, bool) or not (isinstance(ck, int) and ck >= 0 or isinstance(ck, str) and ck.strip()):
        raise ConfigError(
            f"eval.checkpoint={ck!r}: expected latest, policy, an iteration number or a file name"
        )
    if isinstance(ck, str) and ("/" in ck or "\\" in ck):
        raise ConfigError(f"eval.checkpoint={ck!r}: a file name inside RUN/checkpoints/, not a path")
    _trials(cfg, "eval.trials")
    positive_int(cfg, "eval.trials_cuda")
    positive_int(cfg, "eval.trials_cpu")
    seed_value(cfg, "eval.seed")
    limit = positive(cfg, "eval.payload_limit_kg")
    positive(cfg, "eval.torque_limit.window_s")
    in_range(cfg, "eval.torque_limit.max_fraction", 0.0, 1.0, open_hi=True)
    in_range(cfg, "eval.torque_limit.tolerance", 0.0, 1.0, open_hi=True)
    for key in ("domain_randomization", "pushes", "init_noise", "observation_noise"):
        boolean(cfg, f"eval.{key}")

    p = "eval.max_speed"
    _trials(cfg, f"{p}.trials")
    _numbers(cfg, f"{p}.payloads_kg", lo=0.0)
    start = _number(cfg, f"{p}.vx_start")
    stop = _number(cfg, f"{p}.vx_stop")
    if not stop > start:
        raise ConfigError(f"{p}.vx_stop={stop:g}: must be > vx_start={start:g}")
    rate = positive(cfg, f"{p}.ramp_rate")
    hold = non_negative(cfg, f"{p}.hold_s")
    window = positive(cfg, f"{p}.window_s")
    positive(cfg, f"{p}.lead_mps")
    if window > (stop - start) / rate + hold:
        raise ConfigError(f"{p}.window_s={window:g}: longer than the ramp and hold together")

    for p in ("eval.tracking", "eval.energy"):
        _trials(cfg, f"{p}.trials")
        _numbers(cfg, f"{p}.vx_cmd", lo=0.0 if p == "eval.tracking" else math.ulp(0.0))
        _numbers(cfg, f"{p}.payloads_kg", lo=0.0)
        non_negative(cfg, f"{p}.settle_s")
        positive(cfg, f"{p}.measure_s")

    p = "eval.max_payload"
    _trials(cfg, f"{p}.trials")
    _numbers(cfg, f"{p}.payloads_kg", lo=0.0)
    positive(cfg, f"{p}.vx_cmd")
    settle = non_negative(cfg, f"{p}.settle_s")
    course = positive(cfg, f"{p}.course_s")
    if not course > settle:
        raise ConfigError(f"{p}.course_s={course:g}: must be > settle_s={settle:g}")
    in_range(cfg, f"{p}.min_progress", 0.0, 1.0)
    positive(cfg, f"{p}.max_lateral_m")

    v = "eval.video"
    enabled = boolean(cfg, f"{v}.enabled")
    if not names and not enabled:
        raise ConfigError("eval.protocols=[]: nothing to do (name a protocol or set video=true)")
    _number(cfg, f"{v}.vx")
    non_negative(cfg, f"{v}.payload_kg")
    _payload_guard(cfg, limit)
    positive(cfg, f"{v}.seconds")
    fps = positive_int(cfg, f"{v}.fps")
    rate_hz = 1.0 / (positive(cfg, "sim.dt") * positive_int(cfg, "sim.decimation"))
    if fps > rate_hz + 1e-9:
        raise ConfigError(f"{v}.fps={fps}: at most the control rate, {rate_hz:g} Hz")
    for key in ("width", "height"):
        n = positive_int(cfg, f"{v}.{key}")
        if n % 2:
            raise ConfigError(f"{v}.{key}={n}: must be even (H.264 4:2:0)")
        if n > MAX_VIDEO_SIDE:
            raise ConfigError(f"{v}.{key}={n}: at most {MAX_VIDEO_SIDE} (H.264's largest frames, level 6.2)")
    positive(cfg, f"{v}.distance")
    _number(cfg, f"{v}.azimuth")
    in_range(cfg, f"{v}.elevation", -90.0, 90.0)
    if positive_int(cfg, f"{v}.font_size") > int(get(cfg, f"{v}.height")):
        raise ConfigError(f"{v}.font_size={get(cfg, f'{v}.font_size')}: taller than the frame ({v}.height)")
    grid = positive(cfg, f"{v}.grid_m")
    extent = positive(cfg, f"{v}.grid_extent_m")
    if extent < grid:
        raise ConfigError(f"{v}.grid_extent_m={extent:g}: must be >= grid_m={grid:g}")
    in_range(cfg, f"{v}.headlight_ambient", 0.0, 1.0)
    in_range(cfg, f"{v}.headlight_diffuse", 0.0, 1.0)
    positive(cfg, f"{v}.speed_window_s")
    one_of(cfg, f"{v}.gl", GL_BACKENDS)
    boolean(cfg, f"{v}.poster")

    positive_int(cfg, "eval.export.onnx_opset")
    if positive_int(cfg, "eval.export.check_samples") > MAX_CHECK_SAMPLES:
        raise ConfigError(
            f"eval.export.check_samples={get(cfg, 'eval.export.check_samples')}: at most "
            f"{MAX_CHECK_SAMPLES} (the comparison of the exported policy with the network needs hundreds)"
        )
    positive(cfg, "eval.export.check_tolerance")


# Where the evaluation names payload masses (kg), all under eval.payload_limit_kg.
PAYLOAD_KEYS = (
    "eval.max_speed.payloads_kg",
    "eval.tracking.payloads_kg",
    "eval.energy.payloads_kg",
    "eval.max_payload.payloads_kg",
    "eval.video.payload_kg",
)


def _payload_guard(cfg: DictConfig, limit: float) -> None:
    """No evaluation payload above ``eval.payload_limit_kg`` (its comment says why)."""
    for key in PAYLOAD_KEYS:
        v = get(cfg, key)
        heaviest = max(_numbers(cfg, key)) if isinstance(v, ListConfig | list) else float(v)
        if heaviest > limit:
            raise ConfigError(
                f"{key}: {heaviest:g} kg is above eval.payload_limit_kg={limit:g} kg "
                "(conf/eval/default.yaml says why)"
            )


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
    return [f"{g}={o}" for g, o in choices.items() if not str(g).startswith("hydra") and o is not None]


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
        saved = OmegaConf.load(saved_path)
    except Exception as exc:
        raise RunDirError(f"{saved_path}: unreadable ({one_line(exc)})") from None
    choices = _saved_choices(run)
    user = expand_aliases(overrides)
    base = compose(choices, check=False)
    _drop_unknown(saved, base)
    cfg = OmegaConf.merge(_unstruct(base), saved)
    if user:
        fresh = compose([*choices, *user], check=False)
        check_keys(fresh, [*choices, *user])
        for key, delete in _override_keys(user):
            _apply(cfg, fresh, key, delete)
    return validate(cfg)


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
