"""Composing the Hydra config from `conf/` (shipped as `ahc.conf`) and validating it.

A config group is a dataclass beside the code that reads it (Hydra's structured configs): its
fields' types are checked as the config is composed, its choices and ranges by
:func:`validate_groups`. The rules across groups are validators (:func:`register_validator`);
:func:`validate` runs both, so that a bad value fails when the config is built, with one line
naming the key, the value and what was expected.
"""

from __future__ import annotations

import dataclasses
import math
import typing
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


# Modules whose import registers the config groups they declare (in Hydra's ConfigStore) and the
# validators of rules across groups. conf/__init__.py imports them wherever Hydra reads conf/.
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


# conf/config.yaml's entries `experiment@<group>` merge a preset's keys of one option of a group
# (conf/experiment/<preset>/<group>/<option>.yaml) only where that option is chosen. Hydra records
# their choices (`experiment@sim: paper/sim/warp`), which follow from the experiment's and the
# group's: a run's choices are replayed, or compared, without them.
PRESET_OPTION_CHOICE = "experiment@"


def derived_choice(group: str) -> bool:
    """Whether Hydra's choice ``group`` is one of the preset-option entries (it follows from others)."""
    return str(group).startswith(PRESET_OPTION_CHOICE)


def load_config_modules() -> None:
    """Import :data:`VALIDATOR_MODULES` (lazily, so that `--help` stays fast)."""
    import importlib

    for name in VALIDATOR_MODULES:
        importlib.import_module(name)


def validate(cfg: DictConfig) -> DictConfig:
    """Run every registered validator; raise :class:`ConfigError` on the first bad value."""
    load_config_modules()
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
    node = OmegaConf.select(schema, key, default=_MISSING)
    if node is not _MISSING:  # the key is there: its value (`{…}`, `[{…}]`) has one the key lacks
        items = isinstance(node, ListConfig)
        cls = node._metadata.element_type if items else OmegaConf.get_type(node)
        if dataclasses.is_dataclass(cls):
            what = f"an item of {key}" if items else key
            keys = ", ".join(f.name for f in dataclasses.fields(cls))
            return f"{key}: its value has a key that {what} lacks, nothing would read it (its keys: {keys})"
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
    """``+demo=synthetic`` selects a config group (a folder of conf/ or a group of Hydra's
    ConfigStore), ``+train.foo=1`` adds a key."""
    import importlib.resources

    from hydra.core.config_store import ConfigStore
    from hydra.core.object_type import ObjectType

    name = override.lstrip("+").split("=", 1)[0].split("@", 1)[0]
    if name.startswith("hydra"):
        return True  # Hydra's own settings are Hydra's to check
    if importlib.resources.files(CONFIG_MODULE).joinpath(name).is_dir():
        return True
    return ConfigStore.instance().get_type(name.replace(".", "/")) == ObjectType.GROUP


def _keys(cfg: DictConfig, prefix: str = ""):
    """Every dotted key of ``cfg`` (mappings only: list items are values)."""
    for k in cfg.keys():
        key = prefix + str(k)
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
    elif parent in OPEN_KEYS:  # entries the user names: one without a default is added with +
        return f"{key}: {parent} has no {leaf} by default: add it with +{key}=VALUE"
    else:
        hint = f"{parent + ' keys' if parent else 'top-level keys'}: {', '.join(siblings)}"
    return f"{key}: no such key in conf/, nothing would read it ({hint})"


def one_line(exc: BaseException) -> str:
    """Hydra's messages span lines and suggest HYDRA_FULL_ERROR; keep the informative first part
    (of a value that a group's field cannot hold, the key, the value and the type it needs)."""
    typed = _type_error(exc)
    if typed:
        return typed
    text = str(exc).strip() or type(exc).__name__
    text = text.split("Config search path")[0]
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and "HYDRA_FULL_ERROR" not in ln]
    return " ".join(lines) if lines else type(exc).__name__


# OmegaConf's words for the types of a dataclass's fields, in ours.
_EXPECTED = {"Integer": "an integer", "Float": "a number", "Boolean": "true or false", "String": "a string"}


def _type_error(exc: BaseException) -> str | None:
    """``key=value: expected …`` for OmegaConf's ValidationError (raised by itself or as the cause of
    Hydra's "Error merging override"), or None for any other error."""
    import re

    from omegaconf.errors import ValidationError

    cause = exc if isinstance(exc, ValidationError) else exc.__cause__
    key = getattr(cause, "full_key", None)
    if not isinstance(cause, ValidationError) or not key:
        return None
    reason = str(getattr(cause, "msg", "") or cause).splitlines()[0].strip()
    if m := re.search(r"could not be converted to (\w+)", reason):
        reason = f"expected {_EXPECTED.get(m.group(1), m.group(1))}"
    elif "is not a valid bool" in reason:
        reason = "must be true or false"
    elif m := re.search(r"incompatible with type hint 'Union\[(.+)\]'", reason):
        reason = f"expected {' or '.join(m.group(1).split(', '))}"
    elif "is not Optional" in reason:
        reason = "must have a value (not null)"
    elif "is not a ListConfig" in reason:
        reason = "expected a list"
    elif "is not a subclass of" in reason or "is not a DictConfig" in reason or "to Dict[" in reason:
        reason = "expected a mapping of keys"
    return f"{key}={cause.value!r}: {reason}"


# --- small checks shared by the validators and the groups' __post_init__ --------------------


class BadValue(ConfigError):
    """A bad field of a config dataclass, raised by its ``__post_init__`` with the key relative to
    it (``lag_steps=200: …``); :func:`validate_groups` names where it sits (``actuator.``)."""


def config_error(cfg, message: str) -> ConfigError:
    """The error of a bad value of ``cfg``: a :class:`BadValue` (its key relative) for a dataclass."""
    return BadValue(message) if dataclasses.is_dataclass(cfg) else ConfigError(message)


def get(cfg, key: str):
    """Value at a dotted key of a config or a config dataclass, or an error naming the missing key."""
    value: typing.Any
    if dataclasses.is_dataclass(cfg):
        value = cfg
        for part in key.split("."):
            if isinstance(value, list) and part.isdigit():  # `ranges.0`: an item of a list field
                value = value[int(part)] if int(part) < len(value) else _MISSING
            else:
                value = getattr(value, part, _MISSING)
    else:
        value = OmegaConf.select(cfg, key, throw_on_missing=False, default=_MISSING)
    if value is _MISSING:
        raise config_error(cfg, f"{key}: missing from the config")
    return value


_MISSING = object()


def _number(cfg, key: str) -> float:
    value = get(cfg, key)
    if isinstance(value, bool) or not isinstance(value, int | float) or math.isnan(float(value)):
        raise config_error(cfg, f"{key}={value!r}: expected a number")
    return float(value)


def positive(cfg, key: str) -> float:
    v = _number(cfg, key)
    if not v > 0:
        raise config_error(cfg, f"{key}={v:g}: must be > 0")
    return v


def non_negative(cfg, key: str) -> float:
    v = _number(cfg, key)
    if v < 0:
        raise config_error(cfg, f"{key}={v:g}: must be >= 0")
    return v


def in_range(cfg, key: str, lo: float, hi: float, *, open_lo=False, open_hi=False) -> float:
    v = _number(cfg, key)
    bad = (v <= lo if open_lo else v < lo) or (v >= hi if open_hi else v > hi)
    if bad:
        lb, rb = "(" if open_lo else "[", ")" if open_hi else "]"
        raise config_error(cfg, f"{key}={v:g}: must be in {lb}{lo:g}, {hi:g}{rb}")
    return v


def positive_int(cfg, key: str) -> int:
    v = get(cfg, key)
    if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
        raise config_error(cfg, f"{key}={v!r}: must be a positive integer")
    return v


def non_negative_int(cfg, key: str) -> int:
    v = get(cfg, key)
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise config_error(cfg, f"{key}={v!r}: must be an integer >= 0")
    return v


def boolean(cfg, key: str) -> bool:
    v = get(cfg, key)
    if not isinstance(v, bool):
        raise config_error(cfg, f"{key}={v!r}: must be true or false")
    return v


def auto_or_boolean(cfg, key: str) -> str | bool:
    """A switch that is ``auto`` (decided at run time) or true / false."""
    v = get(cfg, key)
    if v != "auto" and not isinstance(v, bool):
        raise config_error(cfg, f"{key}={v!r}: must be auto, true or false")
    return v


def one_of(cfg, key: str, choices: Iterable[str]) -> str:
    v = get(cfg, key)
    choices = tuple(choices)
    if v not in choices:
        raise config_error(cfg, f"{key}={v!r}: must be one of {', '.join(map(str, choices))}")
    return v


def interval(cfg, key: str, *, lo: float = -math.inf, hi: float = math.inf) -> tuple[float, float]:
    """A ``[low, high]`` pair with low <= high inside [lo, hi]."""
    v = get(cfg, key)
    try:
        a, b = (float(x) for x in v)
    except (TypeError, ValueError):
        raise config_error(cfg, f"{key}={v!r}: expected a [low, high] pair") from None
    if not a <= b:
        raise config_error(cfg, f"{key}=[{a:g}, {b:g}]: low must be <= high")
    if a < lo or b > hi:
        raise config_error(cfg, f"{key}=[{a:g}, {b:g}]: must lie inside [{lo:g}, {hi:g}]")
    return a, b


# torch.Generator.manual_seed takes 64-bit seeds; 63 bits keep every seed a positive int64 too.
SEED_LIMIT = 2**63


def seed_value(cfg, key: str) -> int:
    """A seed: an integer in [0, 2^63)."""
    v = get(cfg, key)
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < SEED_LIMIT:
        raise config_error(cfg, f"{key}={v!r}: must be an integer from 0 to 2^63 - 1 (e.g. {key}=0)")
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


# --- the config groups declared as dataclasses ---------------------------------------------


def choices(hint) -> tuple | None:
    """The values a field may take, from its type: ``Annotated[str, Literal["a", "b"]]`` → a, b.

    OmegaConf types the field by the ``str`` (it has no Literal); the Literal is for readers and
    for :func:`instantiate`."""
    for meta in getattr(hint, "__metadata__", ()):
        if typing.get_origin(meta) is typing.Literal:
            return typing.get_args(meta)
    return None


def _is_dataclass_node(node, *, items: bool = False) -> bool:
    """A structured config node (``items``: a list of them) with a value, not an interpolation."""
    if not isinstance(node, ListConfig if items else DictConfig):
        return False
    if node._is_none() or node._is_missing() or node._is_interpolation():
        return False
    return dataclasses.is_dataclass(node._metadata.element_type if items else OmegaConf.get_type(node))


def instantiate(node: DictConfig, key: str):
    """The dataclass of the structured config ``node`` (at ``key``) built from its resolved values:
    each field's choices checked, then its ``__post_init__`` (ranges, rules between its fields).

    Nested dataclasses (and lists of them) are built first, so that an error names the innermost
    key; this is ``OmegaConf.to_object`` with the key added to the dataclass's :class:`BadValue`."""
    cls: typing.Any = OmegaConf.get_type(node)
    hints = typing.get_type_hints(cls, include_extras=True)
    values = {}
    for f in dataclasses.fields(cls):
        child: typing.Any = node._get_node(f.name)
        path = f"{key}.{f.name}"
        if _is_dataclass_node(child):
            values[f.name] = instantiate(child, path)
            continue
        if _is_dataclass_node(child, items=True):  # `stages: list[StageCfg]`: each at `stages.0`, …
            values[f.name] = [instantiate(child._get_node(i), f"{path}.{i}") for i in range(len(child))]
            continue
        v = _resolve(path, node, f.name)
        if OmegaConf.is_config(v):
            v = OmegaConf.to_container(v, resolve=True)
        allowed = choices(hints[f.name])
        if allowed is not None and not any(type(v) is type(a) and v == a for a in allowed):
            raise ConfigError(_choice_message(path, v, allowed))
        values[f.name] = v
    try:
        return cls(**values)
    except BadValue as exc:
        raise ConfigError(f"{key}.{exc}") from None


def _choice_message(key: str, value, allowed: tuple) -> str:
    group, _, leaf = key.partition(".")
    if leaf == "name" and len(allowed) == 1:  # a group option's own name (`sim.name` of sim=mujoco)
        from hydra.core.config_store import ConfigStore

        options = sorted(o.removesuffix(".yaml") for o in ConfigStore.instance().list(group))
        listed = ", ".join(f"{group}={o}" for o in options)
        return f"{key}={value!r}: must be {allowed[0]}, the name of the option chosen (the options: {listed})"
    return f"{key}={value!r}: must be one of {', '.join(map(_yaml_word, allowed))}"


def _yaml_word(value) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


def typed(cfg, key: str, cls) -> DictConfig:
    """The group at ``key`` of ``cfg`` checked against its dataclass ``cls`` (types, choices,
    ranges) and returned typed; a node built by a program or a test (a plain mapping) is typed
    here, a composed one already is. A missing key, one ``cls`` lacks, or a bad value: one
    ConfigError line naming it."""
    from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

    node = get(cfg, key)
    if OmegaConf.get_type(node) is not cls:
        if not OmegaConf.is_config(node):
            node = OmegaConf.create(node)
        missing = _first_missing(node, cls, key)
        if missing:
            raise ConfigError(f"{missing}: missing from the config")
        try:
            node = OmegaConf.merge(OmegaConf.structured(cls), node)
        except ConfigKeyError as exc:
            raise ConfigError(f"{key}.{exc.full_key}: no such key, nothing would read it") from None
        except OmegaConfBaseException as exc:
            raise ConfigError(f"{key}.{one_line(exc)}") from None
    instantiate(node, key)
    return node


def _first_missing(node: DictConfig, cls, key: str) -> str | None:
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name not in node:
            return f"{key}.{f.name}"
        child = node._get_node(f.name)
        if dataclasses.is_dataclass(hints[f.name]) and isinstance(child, DictConfig) and not child._is_none():
            missing = _first_missing(child, hints[f.name], f"{key}.{f.name}")
            if missing:
                return missing
    return None


@register_validator
def validate_groups(cfg: DictConfig) -> None:
    """Every group declared as a dataclass: its choices and its ``__post_init__`` checks (its
    fields' types are OmegaConf's, checked as the config was composed)."""
    for k in cfg.keys():
        node: typing.Any = cfg._get_node(k)
        if k != "hydra" and _is_dataclass_node(node):
            instantiate(node, str(k))
