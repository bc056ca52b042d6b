"""Composing the Hydra config from `conf/` (shipped as `ahc.conf`) and validating it.

Every config group owns a validator (``validate_config``) beside the code that reads it;
:func:`validate` runs them all so that a bad value fails when the config is built, with
one line naming the key, the value and what was expected.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence

from omegaconf import DictConfig, ListConfig, OmegaConf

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
    "ahc.curriculum.config",
    "ahc.envs.config",
    "ahc.envs.task_config",
    "ahc.training_config",
    "ahc.rl.config",
    "ahc.eval.config",
    "ahc.play.config",
    "ahc.report.settings",
    "ahc.ablate",
    "ahc.launch",
    "ahc.loggers",
)


def _load_validators() -> None:
    # Imported lazily so that `ahc show` and `--help` stay fast.
    import importlib

    for name in VALIDATOR_MODULES:
        importlib.import_module(name)


def validate(cfg: DictConfig) -> DictConfig:
    """Run every registered validator; raise :class:`ConfigError` on the first bad value."""
    _load_validators()
    # In VALIDATOR_MODULES order (this module's own first) however the process happened to
    # import them, so that a config with several bad values reports the same one everywhere.
    rank = {name: i for i, name in enumerate(VALIDATOR_MODULES)}
    for fn in sorted(_VALIDATORS, key=lambda fn: rank.get(fn.__module__, -1)):
        fn(cfg)
    return cfg


def compose(overrides: Sequence[str] = (), *, check: bool = True) -> DictConfig:
    """Compose ``conf/config.yaml`` with Hydra overrides, as ``ahc show`` would print it.

    ``check``: refuse keys that ``conf/`` does not have (:func:`check_keys`) and run the validators.
    """
    cfg = _hydra_compose(overrides)
    if check:
        check_keys(cfg, overrides)
        validate(cfg)
    return cfg


def _hydra_compose(overrides: Sequence[str]) -> DictConfig:
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
            return hydra_compose(config_name=CONFIG_NAME, overrides=list(overrides))
    except Exception as exc:  # Hydra raises several types; all mean "bad override"
        message = one_line(exc)
    finally:
        GlobalHydra.instance().clear()
    raise ConfigError(missing_key_message(message, overrides))


def missing_key_message(message: str, overrides: Sequence[str]) -> str:
    """Hydra's "Could not override 'k'. To append to your config use +k=v" suggests a key that no
    code reads: name the key and what the config has instead."""
    import re

    match = re.match(r"Could not override '([^']+)'\. To append to your config use \+", message)
    if not match:
        return message
    key = match.group(1)
    rest = [o for o in overrides if o.lstrip("+~").split("=", 1)[0] != key]
    try:
        schema = _hydra_compose(rest)
    except ConfigError:
        return message
    return _unknown_key_message(key, schema)


# Mappings whose entries the user names (validated by name where they are read): reward-term
# scales (checked against the reward terms) and ablation studies.
OPEN_KEYS = ("env.rewards.scales", "ablate.studies")


def check_keys(cfg: DictConfig, overrides: Sequence[str]) -> None:
    """Refuse a key that ``+key=value`` / ``++key=value`` added and no code reads.

    The schema is ``conf/`` itself: the config composed with the same group choices but without
    the added keys. Any key of ``cfg`` that it lacks (outside :data:`OPEN_KEYS` and ``hydra``)
    is a typo or a leftover, which Hydra would otherwise accept silently.
    """
    added = [o for o in overrides if o.startswith("+") and not _is_group(o)]
    if not added:
        return
    schema = _hydra_compose([o for o in overrides if o not in added])
    for key in _keys(cfg):
        if OmegaConf.select(schema, key, default=_MISSING) is _MISSING:
            raise ConfigError(_unknown_key_message(key, schema))


def _is_group(override: str) -> bool:
    """``+demo=synthetic`` selects a config group (a folder of conf/), ``+train.foo=1`` adds a key."""
    import importlib.resources

    name = override.lstrip("+").split("=", 1)[0].split("@", 1)[0]
    if name.startswith("hydra"):
        return True  # Hydra's own settings are Hydra's to check
    return importlib.resources.files(CONFIG_MODULE).joinpath(name).is_dir()


def _keys(cfg: DictConfig, prefix: str = ""):
    """Every dotted key of ``cfg`` (mappings only: list items are values)."""
    for k in cfg.keys():
        key = f"{prefix}{k}"
        if key == "hydra" or key in OPEN_KEYS:
            continue
        yield key
        node = cfg._get_node(k)
        if isinstance(node, DictConfig) and not node._is_none() and not node._is_missing():
            yield from _keys(node, f"{key}.")


def _unknown_key_message(key: str, schema: DictConfig) -> str:
    import difflib

    # The hint is about the first segment that is missing: in `nosuch.key`, `nosuch`.
    parts = key.split(".")
    depth = next(
        (i for i in range(1, len(parts) + 1) if OmegaConf.select(schema, ".".join(parts[:i]), default=_MISSING) is _MISSING),
        len(parts),
    )  # fmt: skip
    parent, leaf = ".".join(parts[: depth - 1]), parts[depth - 1]
    node = OmegaConf.select(schema, parent) if parent else schema
    siblings = [str(k) for k in node.keys()] if isinstance(node, DictConfig) else []
    close = difflib.get_close_matches(leaf, siblings, n=1)
    if close:
        hint = f"did you mean {parent + '.' if parent else ''}{close[0]}?"
    else:
        hint = f"{parent + ' keys' if parent else 'top-level keys'}: {', '.join(siblings)}"
    return f"{key}: no such key in conf/, nothing would read it ({hint})"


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


def non_negative_int(cfg: DictConfig, key: str) -> int:
    v = get(cfg, key)
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise ConfigError(f"{key}={v!r}: must be an integer >= 0")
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


# torch.Generator.manual_seed takes 64-bit seeds; 63 bits keep every seed a positive int64 too.
SEED_LIMIT = 2**63


def seed_value(cfg: DictConfig, key: str) -> int:
    """A seed: an integer in [0, 2^63)."""
    v = get(cfg, key)
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < SEED_LIMIT:
        raise ConfigError(f"{key}={v!r}: must be an integer from 0 to 2^63 - 1 (e.g. {key}=0)")
    return v


# Keys whose numbers may be ±infinity: limits that infinity switches off (a clip at inf clips
# nothing). Each module that reads such a key registers it with :func:`unbounded`, saying why.
_UNBOUNDED: set[str] = set()


def unbounded(*keys: str) -> None:
    """Let ``keys`` (and their list items) be ±infinity; every other number must be finite."""
    _UNBOUNDED.update(keys)


# An integer setting that torch, numpy or MuJoCo receives must fit a C int64; past that the run
# would crash mid-start (OverflowError) or try to allocate it.
INT_LIMIT = 2**63
# Tensors are float32: a number past its largest (torch.finfo(torch.float32).max) cannot be one.
FLOAT32_MAX = 3.4028234663852886e38


def _leaves(node, prefix: str = ""):
    """(dotted key, the node's container, its key in it) for every value of ``node`` (list items
    as ``key.i``), Hydra's own settings aside."""
    items = enumerate(node) if isinstance(node, ListConfig) else ((k, None) for k in node.keys())
    for k, _ in items:
        key = f"{prefix}{k}"
        if key == "hydra":
            continue
        child = node._get_node(k)
        if isinstance(child, DictConfig | ListConfig) and not child._is_none() and not child._is_missing():
            if OmegaConf.is_interpolation(node, k):
                yield key, node, k
            else:
                yield from _leaves(child, f"{key}.")
        else:
            yield key, node, k


def _resolve(key: str, node, k):
    """The value at ``node[k]`` resolved, or a one-line ConfigError naming what does not resolve."""
    from omegaconf.errors import MissingMandatoryValue, OmegaConfBaseException

    try:
        return node[k]
    except MissingMandatoryValue:
        return None  # `???`: the validator of the key says what it needs
    except OmegaConfBaseException as exc:
        raw = node._get_node(k)._value()
        if isinstance(raw, str) and "${hydra:" in raw:
            return None  # Hydra's resolver: only a Hydra job knows its value
        reason = str(getattr(exc, "msg", "") or exc).splitlines()[0].strip() or type(exc).__name__
        raise ConfigError(f"{key}={raw}: cannot be resolved ({reason})") from None


def resolved(cfg: DictConfig, key: str):
    """The value at the dotted ``key`` resolved (e.g. Hydra's ``hydra.run.dir``), or a one-line
    ConfigError naming what does not resolve."""
    parent, _, leaf = key.rpartition(".")
    node = OmegaConf.select(cfg, parent) if parent else cfg
    if not isinstance(node, DictConfig) or leaf not in node:
        raise ConfigError(f"{key}: missing from the config")
    return _resolve(key, node, leaf)


def _control_step(cfg: DictConfig) -> float | None:
    """``sim.dt`` × ``sim.decimation`` where both are positive numbers, else None."""
    try:
        dt, dec = float(OmegaConf.select(cfg, "sim.dt")), int(OmegaConf.select(cfg, "sim.decimation"))
    except Exception:  # absent or not a number: the sim validator says so
        return None
    return dt * dec if math.isfinite(dt) and dt > 0 and dec > 0 else None


def _is_duration(key: str) -> bool:
    """A key in seconds, by the config's naming: ``*_s`` (``episode_length_s``) or ``seconds``."""
    leaf = key.rsplit(".", 1)[-1]
    return leaf.endswith("_s") or leaf == "seconds"


def _unbounded(key: str) -> bool:
    parts = key.split(".")
    return any(".".join(parts[:i]) in _UNBOUNDED for i in range(1, len(parts) + 1))


@register_validator
def validate_numbers(cfg: DictConfig) -> None:
    """Every value resolves, and every number means something: no NaN, no ±infinity outside the
    keys registered as :func:`unbounded`, no integer past int64. Run before the groups' own
    checks, so that each of those sees finite numbers only. A key named ``*_s`` or ``seconds`` is
    a duration, counted in control steps (``sim.dt`` × ``sim.decimation``)."""
    dt = _control_step(cfg)
    for key, node, k in _leaves(cfg):
        v = _resolve(key, node, k)
        if isinstance(v, bool) or not isinstance(v, int | float):
            continue
        if isinstance(v, float) and math.isnan(v):
            raise ConfigError(f"{key}=nan: expected a number")
        if isinstance(v, float) and math.isinf(v) and not _unbounded(key):
            raise ConfigError(f"{key}={v}: must be finite (infinity means nothing here)")
        if isinstance(v, int) and not -INT_LIMIT <= v < INT_LIMIT:
            raise ConfigError(f"{key}={v}: out of range (an integer setting must lie within ±2^63)")
        if math.isfinite(v) and abs(v) > FLOAT32_MAX:
            raise ConfigError(f"{key}={v:g}: out of range (tensors are float32: at most {FLOAT32_MAX:.3g})")
        if _is_duration(key) and math.isfinite(v) and dt and abs(v) / dt >= INT_LIMIT:
            # A duration becomes a count of control steps (an int64 step counter).
            raise ConfigError(
                f"{key}={v:g}: {v / dt:.3g} control steps of {dt:g} s (sim.dt × sim.decimation), "
                "past a 64-bit step counter"
            )


@register_validator
def validate_top_level(cfg: DictConfig) -> None:
    """conf/config.yaml's own keys that no group validates: the seed and where runs go."""
    if "seed" in cfg:
        seed_value(cfg, "seed")
    if "run_root" in cfg:
        root = get(cfg, "run_root")
        if not isinstance(root, str) or not root.strip():
            raise ConfigError(f"run_root={root!r}: expected a folder (e.g. run_root=runs)")
