"""The `report` config section (conf/report/default.yaml) as a typed, validated object.

Torch-free, so that validating a config (``ahc show``) stays fast.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from omegaconf import DictConfig, OmegaConf

from ahc.config import boolean, get, in_range, positive, positive_int, register_validator, seed_value
from ahc.errors import ConfigError

# `ahc report` ignores these when it groups runs, whatever `report.ignore` says: they
# configure Hydra itself (launcher, sweep folders) or pick the variant file that is expanded
# into the groups it sets.
ALWAYS_IGNORED = ("hydra", "variant")


@dataclass(frozen=True)
class ReportSettings:
    """What `ahc report` needs from the config; the defaults mirror conf/report/default.yaml."""

    failure_fraction: float = 0.5
    moving_speed: float = 0.2
    carried_speeds: tuple[float, ...] = (0.2, 0.5, 1.0, 2.0)
    # The 50 % failure payload's bootstrap (report.capacity): resamples, level, seed.
    capacity: tuple[int, float, int] = (2000, 0.95, 0)
    require_complete: bool = True
    energy_speeds: tuple[float, ...] = (1.0, 2.0)
    tracked_fraction: float = 0.8
    reward_column: str = "episode_return"
    area_column: str = "active_area"
    dpi: int = 150
    out: str = "report"
    # Keys (and dotted prefixes) that place a run or keep its books, not what is compared.
    ignore_keys: tuple[str, ...] = field(default_factory=tuple)

    @property
    def boot(self) -> dict:
        """The bootstrap's keyword arguments (:func:`ahc.eval.capacity.fifty`)."""
        return dict(zip(("resamples", "level", "seed"), self.capacity, strict=True))

    @classmethod
    def from_config(cls, cfg: DictConfig) -> ReportSettings:
        r = cfg.report
        return cls(
            failure_fraction=float(r.failure_fraction),
            moving_speed=float(r.moving_speed),
            carried_speeds=tuple(float(v) for v in r.carried_speeds),
            capacity=(int(r.capacity.resamples), float(r.capacity.level), int(r.capacity.seed)),
            require_complete=bool(r.require_complete),
            energy_speeds=tuple(float(v) for v in r.energy_speeds),
            tracked_fraction=float(r.tracked_fraction),
            reward_column=str(r.reward_column),
            area_column=str(r.area_column),
            dpi=int(r.dpi),
            out=str(r.out),
            ignore_keys=tuple(str(k) for k in r.ignore),
        )


# The figures' resolution: past a printer's 1200 dpi a figure only grows (at 2^40 dpi matplotlib
# would try to allocate it).
MAX_DPI = 1200


@register_validator
def validate_config(cfg: DictConfig) -> None:
    if "report" not in cfg:
        return
    in_range(cfg, "report.failure_fraction", 0.0, 1.0, open_hi=True)
    if positive_int(cfg, "report.dpi") > MAX_DPI:
        raise ConfigError(f"report.dpi={get(cfg, 'report.dpi')}: at most {MAX_DPI} (a printer's resolution)")
    positive(cfg, "report.moving_speed")
    boolean(cfg, "report.require_complete")
    in_range(cfg, "report.tracked_fraction", 0.0, 1.0)
    for key in ("report.energy_speeds", "report.carried_speeds"):
        speeds = get(cfg, key)
        if not OmegaConf.is_list(speeds) or len(speeds) == 0:
            raise ConfigError(f"{key}={speeds!r}: expected a non-empty list of speeds (m/s)")
        for i in range(len(speeds)):
            positive(cfg, f"{key}.{i}")
    positive_int(cfg, "report.capacity.resamples")
    in_range(cfg, "report.capacity.level", 0.0, 1.0, open_lo=True, open_hi=True)
    seed_value(cfg, "report.capacity.seed")
    ignore = get(cfg, "report.ignore")
    if not OmegaConf.is_list(ignore) or not all(isinstance(k, str) and k for k in ignore):
        raise ConfigError(f"report.ignore={ignore!r}: expected a list of keys (e.g. [seed, run_root])")
    for key in ("report.reward_column", "report.area_column", "report.out"):
        value = get(cfg, key)
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{key}={value!r}: expected a non-empty name")


# The marker `ahc ablate` writes into a job folder whose training or evaluation raised: its
# first line is the reason (the report lists it), the traceback follows.
FAILED_MARKER = "FAILED"
