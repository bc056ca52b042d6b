"""Finding run folders under a directory and loading what the report reads from each.

Nothing here raises on a bad run: every problem becomes an :class:`Issue` (what was left out and
why), and a run whose config or metrics cannot be read is returned as skipped.
"""

from __future__ import annotations

import math
import os
import pathlib
from dataclasses import dataclass, field
from typing import cast

import pandas as pd
from omegaconf import DictConfig, ListConfig, OmegaConf

from ahc.config import derived_choice
from ahc.errors import brief
from ahc.eval import failures
from ahc.report.settings import FAILED_MARKER

# Keys of a curriculum snapshot that Fig 3 reads (ahc.curriculum.base.VelocityCurriculum.snapshot).
SNAPSHOT_KEYS = ("iteration", "vx_edges", "vx_marginal", "vx_counts_total")


@dataclass(frozen=True)
class Protocol:
    """One eval CSV of `ahc eval`: its condition keys, metrics and failure flag.

    A trial *failed* when its flag is 1; the capacity protocols (max_speed, max_payload) by
    ``ahc eval``'s failure modes (:mod:`ahc.eval.failures`): max_speed also when a joint sat at
    its torque limit or its best sustained speed stayed below ``min_speed``
    (``report.moving_speed``): a robot that falls has not carried its payload, nor one that only
    stands under it. ``optional``: numeric columns of newer CSVs (read where present).
    """

    file: str
    keys: tuple[str, ...]
    metrics: tuple[str, ...]
    fail: str
    min_speed_failure: bool = False
    capacity: bool = False
    optional: tuple[str, ...] = ()

    @property
    def columns(self) -> tuple[str, ...]:
        return (*self.keys, "trial", *self.metrics, self.fail)

    @property
    def name(self) -> str:
        return self.file.removesuffix(".csv")

    def failed(self, df: pd.DataFrame, min_speed: float) -> pd.Series:
        if self.capacity:
            return pd.Series(failures.failed(self.name, df, min_speed), index=df.index)
        return df[self.fail] == 1


# The failure modes' columns (ahc.eval.failures): CSVs written before them lack them.
TORQUE_COLUMNS = ("torque_limited", "torque_frac")
PROTOCOLS = {
    "max_speed": Protocol(
        "max_speed.csv",
        ("payload_kg",),
        ("max_speed",),
        "fell",
        min_speed_failure=True,
        capacity=True,
        optional=TORQUE_COLUMNS,
    ),
    "tracking": Protocol("tracking.csv", ("vx_cmd", "payload_kg"), ("rmse",), "fell"),
    "energy": Protocol("energy.csv", ("vx_cmd", "payload_kg"), ("power_w", "cot", "mean_speed"), "fell"),
    "max_payload": Protocol(
        "max_payload.csv",
        ("payload_kg",),
        ("mean_speed",),
        "failed",
        capacity=True,
        optional=("progress_m", "lateral_m", *TORQUE_COLUMNS),
    ),
}
# The failure mode as `ahc eval` named it (text; newer capacity CSVs).
FAILURE_COLUMN = "failure"


@dataclass
class Issue:
    """Something the report left out: ``scope`` is "run" (the whole run) or the part skipped."""

    run: str
    scope: str
    reason: str


@dataclass
class Machine:
    """Where a run's calls ran, from the machine.txt that benchmarks/device/study.sh writes (a
    GPU line and a ``commit`` line per call, nvidia-smi's CSV header before each): the GPUs and
    commits in the order the calls named them, each once."""

    gpus: list[str]
    commits: list[str]

    @classmethod
    def read(cls, path: pathlib.Path) -> Machine | None:
        try:
            lines = path.read_text(errors="replace").splitlines()
        except OSError:
            return None
        gpus: list[str] = []
        commits: list[str] = []
        for line in (ln.strip() for ln in lines):
            if not line or line.startswith(("#", "name,", "/")) or "\t/" in line:
                continue  # a comment, nvidia-smi's header, du's line of a cache
            if line.startswith("commit "):
                found, value = commits, line.split()[1][:7]
            elif line.startswith("no nvidia-smi"):
                found, value = gpus, "no GPU"
            else:
                found, value = gpus, line.split(",")[0]
            if value not in found:
                found.append(value)
        return cls(gpus, commits)


@dataclass
class Run:
    """One run folder, loaded. ``metrics`` is None for a skipped run."""

    path: pathlib.Path
    name: str
    config: DictConfig | None = None
    overrides: list[str] = field(default_factory=list)
    choices: dict[str, str] | None = None  # Hydra's group choices (.hydra/hydra.yaml), if saved
    metrics: pd.DataFrame | None = None
    snapshots: list[dict] = field(default_factory=list)
    eval: dict[str, pd.DataFrame] = field(default_factory=dict)
    failed: str | None = None  # FAILED marker's reason
    planned_iterations: int | None = None
    machine: Machine | None = None  # what its machine.txt says, where it has one

    @property
    def seed(self):
        return OmegaConf.select(self.config, "seed", default=None) if self.config is not None else None

    @property
    def iterations(self) -> int:
        return int(self.metrics["iteration"].max()) if self.metrics is not None and len(self.metrics) else 0

    @property
    def complete(self) -> bool:
        return self.planned_iterations is None or self.iterations >= self.planned_iterations


def find_runs(root: pathlib.Path, *, exclude: pathlib.Path | None = None) -> list[pathlib.Path]:
    """Folders under ``root`` (itself included) holding ``.hydra/config.yaml``, sorted.

    A run's own subfolders are not searched (runs do not nest), nor hidden folders, nor
    ``exclude`` (the report's output folder).
    """
    found = []
    for dirpath, dirnames, _ in os.walk(root):
        here = pathlib.Path(dirpath)
        if (here / ".hydra" / "config.yaml").is_file():
            found.append(here)
            dirnames[:] = []
            continue
        dirnames[:] = sorted(
            d for d in dirnames if not d.startswith(".") and (exclude is None or here / d != exclude)
        )
    return sorted(found)


def _first_line(exc: BaseException) -> str:
    return brief(exc)


def load_run(path: pathlib.Path, root: pathlib.Path, settings, issues: list[Issue]) -> Run:
    """Load one run; append what was skipped to ``issues``. ``metrics`` stays None if skipped."""
    name = str(path.relative_to(root)) if path != root else path.name
    run = Run(path=path, name=name)

    def skip(scope: str, reason: str) -> None:
        issues.append(Issue(name, scope, reason))

    marker = path / FAILED_MARKER
    if marker.is_file():
        try:
            lines = marker.read_text(errors="replace").strip().splitlines()
        except OSError as exc:
            lines = [_first_line(exc)]
        run.failed = lines[0] if lines else "failed (no reason recorded)"
        skip("job", f"job failed: {run.failed}")

    try:
        cfg = OmegaConf.load(path / ".hydra" / "config.yaml")
        if not isinstance(cfg, DictConfig):
            raise ValueError("not a mapping")
        run.config = cfg
    except Exception as exc:
        skip("run", f".hydra/config.yaml unreadable ({_first_line(exc)})")
        return run
    try:
        ov = OmegaConf.load(path / ".hydra" / "overrides.yaml")
        if not isinstance(ov, ListConfig) or not all(isinstance(o, str) for o in ov):
            raise ValueError("not a list of overrides")
        run.overrides = [str(o) for o in ov]
    except Exception as exc:
        skip("run", f".hydra/overrides.yaml unreadable ({_first_line(exc)})")
        return run
    run.choices = _hydra_choices(path / ".hydra" / "hydra.yaml")
    run.machine = Machine.read(path / "machine.txt")  # None where it has none
    planned = OmegaConf.select(cfg, "train.iterations", default=None)
    run.planned_iterations = (
        int(planned) if isinstance(planned, int) and not isinstance(planned, bool) else None
    )

    metrics = _csv_file(path / "metrics.csv")
    if not metrics.is_file():
        skip("run", "no metrics.csv (training never finished an iteration)")
        return run
    try:
        torn = _check_rows(metrics)
        df = pd.read_csv(metrics)
        if "iteration" not in df.columns:
            raise ValueError("no 'iteration' column")
        if torn:
            df = df.iloc[:-1]
        df["iteration"] = pd.to_numeric(df["iteration"], errors="raise")
        _check_iterations(df["iteration"])
    except _Unlike as exc:
        skip("run", f"metrics.csv {exc}: left out")
        return run
    except Exception as exc:
        skip("run", f"metrics.csv unreadable ({_first_line(exc)})")
        return run
    if torn:
        skip("training", "metrics.csv's last row is torn (the run stopped while writing it): left out")
    if df.empty:
        skip("run", "metrics.csv has no iterations yet")
        return run
    for col in (settings.reward_column, settings.area_column):
        if col not in df.columns:
            skip("training", f"metrics.csv has no column {col!r}; its curve is blank")
            df[col] = math.nan
        df[col] = pd.to_numeric(df[col], errors="coerce")
    run.metrics = df
    if not run.complete:
        apart = " (reported apart, marked unfinished)" if settings.require_complete else ""
        skip("partial", f"trained {run.iterations}/{run.planned_iterations} iterations{apart}")

    run.snapshots = _load_snapshots(path / "curriculum", skip)
    _load_eval(run, settings, skip)
    return run


def _check_rows(path: pathlib.Path) -> bool:
    """Whether metrics.csv's last line is torn (no line end: a writer stopped mid-row, where a
    cut number still parses); a ValueError for any other row whose width is not the header's."""
    import csv
    import gzip
    import io

    raw = gzip.open(path).read() if path.suffix == ".gz" else path.read_bytes()
    text = raw.decode("utf-8")
    torn = bool(text) and not text.endswith("\n")
    rows = list(csv.reader(io.StringIO(text, newline="")))
    body = rows[1:-1] if torn else rows[1:]
    for i, row in enumerate(body, start=2):
        if rows and len(row) != len(rows[0]):
            raise ValueError(f"row {i} has {len(row)} fields, the header {len(rows[0])}")
    return torn and len(rows) > 1


class _Unlike(ValueError):
    """A metrics.csv that parses but does not hold one run's rows once each."""


def _check_iterations(iterations: pd.Series) -> None:
    """One row per iteration, in order: a repeated or out-of-order iteration means two writers
    or rows kept across a restart; their numbers would count twice."""
    bad = iterations[iterations.diff() <= 0]
    if len(bad):
        repeated = sorted(set(iterations[iterations.duplicated(keep=False)].astype(int)))
        said = f"repeats iteration(s) {_spans(repeated)}" if repeated else "has iterations out of order"
        raise _Unlike(f"{said} (two writers, or a restart that kept its rows)")


def _spans(values: list[int]) -> str:
    """1, 2, 3, 7 -> "1-3, 7"."""
    out: list[str] = []
    start: int | None = None
    for a, b in zip([None, *values], [*values, None], strict=True):
        if start is None:
            start = b
        elif b is None or b != cast(int, a) + 1:  # a is a value once start is
            out.append(f"{start}" if start == a else f"{start}-{a}")
            start = b
    return ", ".join(out)


def _csv_file(path: pathlib.Path) -> pathlib.Path:
    """``path``, or its gzipped copy ``path.gz`` where only that exists (committed results keep
    their CSVs compressed: they travel with every checkout)."""
    gz = path.with_name(path.name + ".gz")
    return gz if not path.is_file() and gz.is_file() else path


def _hydra_choices(path: pathlib.Path) -> dict[str, str] | None:
    """Hydra's final config-group choices (``hydra.runtime.choices``, less those that follow from
    others: :func:`ahc.config.derived_choice`), or None."""
    if not path.is_file():
        return None
    try:
        choices = OmegaConf.select(OmegaConf.load(path), "hydra.runtime.choices", default=None)
        if choices is None:
            return None
        return {str(k): str(v) for k, v in choices.items() if not derived_choice(k)}
    except Exception:
        return None  # then the choices are recomposed from overrides.yaml


def _load_snapshots(folder: pathlib.Path, skip) -> list[dict]:
    import torch

    files = sorted(folder.glob("iter_*.pt")) if folder.is_dir() else []
    if not files:
        skip("fig3", "no curriculum snapshots")
        return []
    snaps, bad = [], []
    for f in files:
        try:
            s = torch.load(f, map_location="cpu", weights_only=True)
            missing = [k for k in SNAPSHOT_KEYS if not isinstance(s, dict) or k not in s]
            if missing:
                raise ValueError(f"no {', '.join(missing)}")
            snaps.append(
                {
                    "iteration": int(s["iteration"]),
                    "vx_edges": s["vx_edges"].double().numpy(),
                    "vx_marginal": s["vx_marginal"].double().numpy(),
                    "vx_counts_total": s["vx_counts_total"].double().numpy(),
                    "payload_stage": int(s["payload_stage"]) if "payload_stage" in s else None,
                    # The envs' payloads at the snapshot, 1 kg bins from 0 (newer runs only).
                    "payload_kg_hist": s["payload_kg_hist"].double().numpy()
                    if "payload_kg_hist" in s
                    else None,
                }
            )
        except Exception as exc:
            bad.append(f"{f.name}: {_first_line(exc)}")
    if bad:
        more = f" (+{len(bad) - 1} more)" if len(bad) > 1 else ""
        skip("fig3", f"{len(bad)} unreadable snapshot(s) left out: {bad[0]}{more}")
    return sorted(snaps, key=lambda s: s["iteration"])


def _load_eval(run: Run, settings, skip) -> None:
    folder = run.path / "eval"
    if not folder.is_dir():
        skip("eval", "no eval/ (run `ahc eval RUN`); training curves only")
        return
    for proto_name, proto in PROTOCOLS.items():
        f = _csv_file(folder / proto.file)
        if not f.is_file():
            skip("eval", f"no eval/{proto.file}")
            continue
        try:
            raw = pd.read_csv(f)
            missing = [c for c in proto.columns if c not in raw.columns]
            if missing:
                raise ValueError(f"missing column(s) {', '.join(missing)}")
            numeric = [*proto.columns, *(c for c in proto.optional if c in raw.columns)]
            df = raw[numeric].apply(pd.to_numeric, errors="raise")
            if proto.capacity and FAILURE_COLUMN in raw.columns:
                df[FAILURE_COLUMN] = raw[FAILURE_COLUMN].astype(str)
            if not df[proto.fail].isin([0, 1]).all():
                raise ValueError(f"{proto.fail} must be 0 or 1")
            if df.empty:
                raise ValueError("no trials")
        except Exception as exc:
            skip("eval", f"eval/{proto.file} unreadable ({_first_line(exc)})")
            continue
        run.eval[proto_name] = df
    _check_one_checkpoint(run, folder / "eval.json", skip)


def _check_one_checkpoint(run: Run, path: pathlib.Path, skip) -> None:
    """Flag an eval/ whose protocols were run on different checkpoints (``ahc eval`` of one
    protocol keeps the others' results): its tables would mix policies."""
    import json

    try:
        protocols = json.loads(path.read_text()).get("protocols", {})
        iters = {name: p.get("checkpoint_iteration") for name, p in protocols.items() if name in run.eval}
    except (OSError, ValueError, AttributeError):
        return
    if len(set(iters.values())) > 1:
        said = ", ".join(f"{n} at {i}" for n, i in sorted(iters.items()))
        skip("eval", f"eval/ mixes checkpoints ({said}): rerun `ahc eval RUN` for one policy")
