"""The ``report`` config group, the settings of ``ahc report``, as a dataclass (Hydra's structured
configs, in its ConfigStore), and the typed view the report code reads.

Torch-free, so that validating a config (``ahc show``) stays fast.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from ahc.config import BadValue, get, in_range, positive, positive_int, seed_value

# `ahc report` ignores these when it groups runs, whatever `report.ignore` says: they
# configure Hydra itself (launcher, sweep folders) or pick the variant file that is expanded
# into the groups it sets.
ALWAYS_IGNORED = ("hydra", "variant")
# The figures' resolution: past a printer's 1200 dpi a figure only grows (at 2^40 dpi matplotlib
# would try to allocate it).
MAX_DPI = 1200

# Keys (and key prefixes) that place a run or keep its books rather than define what it learns:
# runs that differ only in these are seeds of one experiment. The compile / CUDA-graph / padding
# levers compute the same steps (docs/benchmarks.md, "The throughput levers measured"); amp and
# matmul_precision change the arithmetic, so they count.
IGNORED_KEYS = [
    "seed",
    "run_root",
    "resume",
    "device",
    "torch_threads",
    "logger",
    "distributed",
    "nproc_per_node",
    "eval",
    "play",
    "ablate",
    "report",
    "train.checkpoint_every",
    "train.keep_checkpoints",
    "train.snapshot_every",
    "train.log_every",
    "train.reward_window",
    "train.cuda_graph",
    "train.cuda_graph_warmup",
    "train.time_limit_s",  # where a slot of one command ended, not what the run learned
    "sim.threads",
    "sim.device",
    "sim.graph",
    "sim.compile",
    "sim.verbose",
    "sim.overflow_check_every",
    "sim.on_overflow",
    "env.compile",
    "algo.compile",
    "algo.cuda_graph",
    "algo.networks.align_inputs",
]


@dataclass
class CapacityCfg:
    """The 50 % failure payload: a logistic fit of failure against payload per run, with a
    percentile bootstrap interval (trials resampled with replacement within each payload;
    ahc.eval.capacity)."""

    # A 95 % percentile interval's tails (50 resamples each side at 2000) settle at 1000-2000
    # (Efron & Tibshirani 1993, §13); a two-parameter fit costs milliseconds each.
    resamples: int = 2000
    level: float = 0.95  # the interval's coverage: the conventional 95 %
    seed: int = 0  # of the resampling, so the same trials give the same interval

    def __post_init__(self) -> None:
        positive_int(self, "resamples")
        in_range(self, "level", 0.0, 1.0, open_lo=True, open_hi=True)
        seed_value(self, "seed")


@dataclass
class ReportCfg:
    """``ahc report RUNS_DIR [OVERRIDES…]``: how a folder of runs becomes tables and figures (README,
    "Reproducing the paper"). Trials are averaged inside a run first (metrics over the trials that
    did not fall), then runs of one variant over seeds: mean ± sample std (ddof=1, blank with one)."""

    # A condition (a payload; a (v_x^cmd, payload) cell) is a failure, × in the tables, when more
    # than this fraction of its trials fell (max_payload: failed the course), averaged over the
    # seeds: "most trials". 0.99: a failure only where (almost) every trial failed.
    failure_fraction: float = 0.5
    # max_speed: a trial carried its payload when its best sustained forward speed (before any
    # fall) reached this (m/s): a slow walk, well above the few cm/s drift of a robot that only
    # stands (measured on a 30-iteration policy); standing still under 25 kg is not carrying it.
    moving_speed: float = 0.2
    # max_speed's capacities are also given with each of these as the speed a trial must reach to
    # have carried its payload (m/s), fixed before the second study's first run: 0.2 moving_speed
    # (the first study's verdicts); 0.5 the tracking grid's slowest command and the 1 m/s course's
    # eval.max_payload.min_progress; 1.0 Table II's command; 2.0 the faster of Fig 6's speeds.
    carried_speeds: list[float] = field(default_factory=lambda: [0.2, 0.5, 1.0, 2.0])
    capacity: CapacityCfg = field(default_factory=CapacityCfg)
    # A run that stopped before its train.iterations is a variant of its own, "… (unfinished)",
    # beside the finished seeds but never averaged with them; false: count it as a seed.
    require_complete: bool = True
    # Commanded speeds (m/s) of the energy comparison: Fig 6 and the gate's average power saving
    # are at the paper's 1 and 2 m/s.
    energy_speeds: list[float] = field(default_factory=lambda: [1.0, 2.0])
    # The gate's power saving compares two variants at a condition only where both ran at least
    # this fraction of the commanded speed (a robot that stands draws less power without saving any).
    tracked_fraction: float = 0.8
    # metrics.csv columns behind Fig 7 and training.csv: the mean episode return and the command
    # area (active cells × cell area, m/s·rad/s, the paper's "command area").
    reward_column: str = "episode_return"
    area_column: str = "active_area"
    dpi: int = 150  # PNG resolution: sharp on screen and at column width in a PDF
    out: str = "report"  # the folder inside RUNS_DIR that receives the CSVs, PNGs and report.md
    # Keys (and key prefixes) whose values do not set runs apart (:data:`IGNORED_KEYS`); every
    # other key, as the run's saved config holds it, makes separate rows, named by it
    # (e.g. "AHC (train.iterations=2)").
    ignore: list[str] = field(default_factory=lambda: list(IGNORED_KEYS))

    def __post_init__(self) -> None:
        in_range(self, "failure_fraction", 0.0, 1.0, open_hi=True)
        if positive_int(self, "dpi") > MAX_DPI:
            raise BadValue(f"dpi={self.dpi}: at most {MAX_DPI} (a printer's resolution)")
        positive(self, "moving_speed")
        in_range(self, "tracked_fraction", 0.0, 1.0)
        for key in ("energy_speeds", "carried_speeds"):
            speeds = get(self, key)
            if len(speeds) == 0:
                raise BadValue(f"{key}={speeds!r}: expected a non-empty list of speeds (m/s)")
            for i in range(len(speeds)):
                positive(self, f"{key}.{i}")
        if not all(self.ignore):
            raise BadValue(f"ignore={self.ignore!r}: expected a list of keys (e.g. [seed, run_root])")
        for key in ("reward_column", "area_column", "out"):
            if not get(self, key):
                raise BadValue(f"{key}='': expected a non-empty name")


ConfigStore.instance().store(group="report", name="default", node=ReportCfg)


@dataclass(frozen=True)
class ReportSettings:
    """What `ahc report` needs from the config (the ``report`` group, :class:`ReportCfg`)."""

    failure_fraction: float
    moving_speed: float
    carried_speeds: tuple[float, ...]
    # The 50 % failure payload's bootstrap (report.capacity): resamples, level, seed.
    capacity: tuple[int, float, int]
    require_complete: bool
    energy_speeds: tuple[float, ...]
    tracked_fraction: float
    reward_column: str
    area_column: str
    dpi: int
    out: str
    # Keys (and dotted prefixes) that place a run or keep its books, not what is compared.
    ignore_keys: tuple[str, ...]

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


# The marker `ahc ablate` writes into a job folder whose training or evaluation raised: its
# first line is the reason (the report lists it), the traceback follows.
FAILED_MARKER = "FAILED"
