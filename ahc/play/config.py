"""The ``play`` config group (``conf/play/default.yaml``): its validator and the run's config for play.

Torch-free on purpose, like :mod:`ahc.eval.config`: validating a config imports no viewer code.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from omegaconf import DictConfig, ListConfig

from ahc.config import get, in_range, non_negative, positive, positive_int, register_validator
from ahc.errors import ConfigError

# play.command's entries and the config ranges their sliders span.
COMMAND_RANGES = (
    ("v_x", "commands.vx_limits"),
    ("v_y", "commands.vy_range"),
    ("ω_z", "commands.wz_limits"),
)


def _numbers(cfg: DictConfig, key: str, n: int) -> list[float]:
    v = get(cfg, key)
    ok = isinstance(v, ListConfig | list) and len(v) == n
    ok = ok and all(not isinstance(x, bool) and isinstance(x, int | float) for x in v)
    if not ok or not all(math.isfinite(float(x)) for x in v):
        raise ConfigError(f"{key}={v!r}: expected a list of {n} numbers")
    return [float(x) for x in v]


@register_validator
def validate_play(cfg: DictConfig) -> None:
    if "play" not in cfg:
        return
    p = "play"
    pre = get(cfg, f"{p}.run_overrides")
    if not isinstance(pre, ListConfig | list) or not all(isinstance(o, str) and "=" in o for o in pre):
        raise ConfigError(f"{p}.run_overrides={pre!r}: expected a list of key=value overrides")
    positive_int(cfg, f"{p}.num_envs")
    non_negative(cfg, f"{p}.env_spacing")
    host = get(cfg, f"{p}.host")
    if not isinstance(host, str) or not host.strip():
        raise ConfigError(f"{p}.host={host!r}: expected a host name or address")
    port = get(cfg, f"{p}.port")
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ConfigError(f"{p}.port={port!r}: expected an integer in [0, 65535] (0: any free port)")
    top = positive(cfg, f"{p}.max_speed")
    in_range(cfg, f"{p}.speed", 0.0, top, open_lo=True)
    command = _numbers(cfg, f"{p}.command", 3)
    for (name, key), value in zip(COMMAND_RANGES, command, strict=True):
        lo, hi = _numbers(cfg, key, 2)
        if not lo <= value <= hi:
            raise ConfigError(f"{p}.command: {name} = {value:g} is outside {key} [{lo:g}, {hi:g}]")
    heaviest = positive(cfg, f"{p}.payload_max_kg")
    in_range(cfg, f"{p}.payload_kg", 0.0, heaviest)
    non_negative(cfg, f"{p}.push_speed")
    positive(cfg, f"{p}.window_s")
    positive(cfg, f"{p}.readout_hz")
    positive(cfg, f"{p}.fps")
    positive(cfg, f"{p}.camera.distance")
    in_range(cfg, f"{p}.camera.azimuth", -math.inf, math.inf)
    in_range(cfg, f"{p}.camera.elevation", -90.0, 90.0)
    cell = positive(cfg, f"{p}.floor.cell_m")
    size = positive(cfg, f"{p}.floor.size_m")
    if size < cell:
        raise ConfigError(f"{p}.floor.size_m={size:g}: must be >= floor.cell_m={cell:g}")


def play_config(run, overrides: Sequence[str] = ()) -> DictConfig:
    """:func:`~ahc.eval.config.run_config` with ``play.run_overrides`` before ``overrides``.

    ``play.run_overrides`` is read first (the run's own, today's default or the command line's),
    from a composition without the other overrides: those may name keys that exist only after
    it (``sim.threads`` on a GPU run, whose saved sim=warp has none).
    """
    from ahc.eval.config import run_config

    own = [o for o in overrides if o.partition("=")[0].lstrip("+~") == "play.run_overrides"]
    pre = [str(o) for o in run_config(run, own).play.run_overrides]
    return run_config(run, [*pre, *overrides])
