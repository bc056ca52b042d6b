"""Composing the Hydra config from `conf/` (shipped as `ahc.conf`) and validating it.

Every config group owns a validator (``validate_config``) beside the code that reads it;
:func:`validate` runs them all so that a bad value fails when the config is built, with
one line naming the key, the value and what was expected.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence

from omegaconf import DictConfig, OmegaConf

from ahc.errors import ConfigError

CONFIG_MODULE = "ahc.conf"
CONFIG_NAME = "config"

_VALIDATORS: list[Callable[[DictConfig], None]] = []


def register_validator(fn: Callable[[DictConfig], None]) -> Callable[[DictConfig], None]:
    """Add a validator run by :func:`validate` (used as a decorator by each layer)."""
    _VALIDATORS.append(fn)
    return fn


# Modules whose import registers validators for the config groups they read.
VALIDATOR_MODULES = (
    "ahc.curriculum.factory",
    "ahc.envs.config",
    "ahc.envs.task_config",
    "ahc.rl.config",
    "ahc.eval.config",
    "ahc.play.config",
    "ahc.report.settings",
    "ahc.distributed",
)


def _load_validators() -> None:
    # Imported lazily so that `ahc show` and `--help` stay fast.
    import importlib

    for name in VALIDATOR_MODULES:
        importlib.import_module(name)


def validate(cfg: DictConfig) -> DictConfig:
    """Run every registered validator; raise :class:`ConfigError` on the first bad value."""
    _load_validators()
    for fn in _VALIDATORS:
        fn(cfg)
    return cfg


def compose(overrides: Sequence[str] = (), *, check: bool = True) -> DictConfig:
    """Compose ``conf/config.yaml`` with Hydra overrides, as ``ahc show`` would print it."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
            cfg = hydra_compose(config_name=CONFIG_NAME, overrides=list(overrides))
    except Exception as exc:  # Hydra raises several types; all mean "bad override"
        raise ConfigError(one_line(exc)) from None
    finally:
        GlobalHydra.instance().clear()
    return validate(cfg) if check else cfg


def one_line(exc: BaseException) -> str:
    """Hydra's messages span lines and suggest HYDRA_FULL_ERROR; keep the informative first part."""
    text = str(exc).strip() or type(exc).__name__
    text = text.split("Config search path")[0]
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and "HYDRA_FULL_ERROR" not in ln]
    return " ".join(lines) if lines else type(exc).__name__


# --- small checks shared by the validators -------------------------------------------------


def get(cfg: DictConfig, key: str):
    """Value at a dotted key, or a ConfigError naming the missing key."""
    value = OmegaConf.select(cfg, key, throw_on_missing=False, default=_MISSING)
    if value is _MISSING:
        raise ConfigError(f"{key}: missing from the config")
    return value


_MISSING = object()


def _number(key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or math.isnan(float(value)):
        raise ConfigError(f"{key}={value!r}: expected a number")
    return float(value)


def positive(cfg: DictConfig, key: str) -> float:
    v = _number(key, get(cfg, key))
    if not v > 0:
        raise ConfigError(f"{key}={v:g}: must be > 0")
    return v


def non_negative(cfg: DictConfig, key: str) -> float:
    v = _number(key, get(cfg, key))
    if v < 0:
        raise ConfigError(f"{key}={v:g}: must be >= 0")
    return v


def in_range(cfg: DictConfig, key: str, lo: float, hi: float, *, open_lo=False, open_hi=False) -> float:
    v = _number(key, get(cfg, key))
    bad = (v <= lo if open_lo else v < lo) or (v >= hi if open_hi else v > hi)
    if bad:
        lb, rb = "(" if open_lo else "[", ")" if open_hi else "]"
        raise ConfigError(f"{key}={v:g}: must be in {lb}{lo:g}, {hi:g}{rb}")
    return v


def positive_int(cfg: DictConfig, key: str) -> int:
    v = get(cfg, key)
    if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
        raise ConfigError(f"{key}={v!r}: must be a positive integer")
    return v


def boolean(cfg: DictConfig, key: str) -> bool:
    v = get(cfg, key)
    if not isinstance(v, bool):
        raise ConfigError(f"{key}={v!r}: must be true or false")
    return v


def auto_or_boolean(cfg: DictConfig, key: str) -> str | bool:
    """A switch that is ``auto`` (decided at run time) or true / false."""
    v = get(cfg, key)
    if v != "auto" and not isinstance(v, bool):
        raise ConfigError(f"{key}={v!r}: must be auto, true or false")
    return v


def one_of(cfg: DictConfig, key: str, choices: Iterable[str]) -> str:
    v = get(cfg, key)
    choices = tuple(choices)
    if v not in choices:
        raise ConfigError(f"{key}={v!r}: must be one of {', '.join(map(str, choices))}")
    return v


def interval(
    cfg: DictConfig, key: str, *, lo: float = -math.inf, hi: float = math.inf
) -> tuple[float, float]:
    """A ``[low, high]`` pair with low <= high inside [lo, hi]."""
    v = get(cfg, key)
    try:
        a, b = (float(x) for x in v)
    except (TypeError, ValueError):
        raise ConfigError(f"{key}={v!r}: expected a [low, high] pair") from None
    if not a <= b:
        raise ConfigError(f"{key}=[{a:g}, {b:g}]: low must be <= high")
    if a < lo or b > hi:
        raise ConfigError(f"{key}=[{a:g}, {b:g}]: must lie inside [{lo:g}, {hi:g}]")
    return a, b
