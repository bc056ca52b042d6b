"""`ahc ablate [OVERRIDES…]`: the default AHC configuration and each variant the overrides name,
times ``ablate.seeds``, as one Hydra multirun in one sweep folder; each job trains, then
evaluates; then `ahc report` on the folder (README, "Reproducing the paper")."""

from __future__ import annotations

import datetime
import itertools
import logging
import pathlib
import sys
import traceback
from collections.abc import Sequence
from dataclasses import dataclass

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from ahc.config import CONFIG_MODULE, BadValue, compose, one_line
from ahc.errors import AhcError, ConfigError
from ahc.hydra_app import (
    check_machine,
    compose_with_hydra,
    default_experiment,
    requeue_when_stopped,
    requeued,
    split_args,
    train_job,
)
from ahc.report.settings import FAILED_MARKER, ReportSettings
from ahc.rundir import LOCK, claim_new_folder

log = logging.getLogger("ahc.ablate")

# Exit code when every input was fine but some jobs failed (2 stays "bad input").
EXIT_JOBS_FAILED = 1
# The sweep folder when ablate.dir is null: beside `ahc train`'s runs, named by the start time.
SWEEP_DIR_FORMAT = "ablate_%Y-%m-%d_%H-%M-%S"
# Flags that only print something (the first job's config): no job runs, nothing to report on.
INFORMATIONAL = ("--cfg", "-c", "--info", "-i", "--help", "-h", "--hydra-help")


def variant_names() -> list[str]:
    """The options of the `variant` group (conf/variant/*.yaml)."""
    import importlib.resources

    folder = importlib.resources.files(CONFIG_MODULE).joinpath("variant")
    return sorted(p.name.removesuffix(".yaml") for p in folder.iterdir() if p.name.endswith(".yaml"))


@dataclass
class AblateCfg:
    """The schema of conf/ablate/default.yaml (its values): an override of a key in ``settings``,
    or of Hydra, applies to every job; any other is an axis, its default value joined to it
    (``gate=off`` sweeps gate=on,off); the jobs are the axes' cross product times ``seeds``."""

    seeds: list[int] = MISSING  # the `seed` of each job of every variant; mean ± std over them
    # The sweep folder (Hydra's sweep dir): a subfolder per job, report/ beside them;
    # null: RUN_ROOT/ablate_<date>_<time>.
    dir: str | None = MISSING
    # Keys and key prefixes every job shares (sweeping one is an error); `ahc report` sets apart
    # runs that differ in any of them but report.ignore's.
    settings: list[str] = MISSING
    # `ahc ablate NAME` sweeps the variants (conf/variant/) of study NAME.
    studies: dict[str, list[str]] = MISSING
    evaluate: bool = MISSING  # evaluate each job after training (`ahc eval`, the eval group)

    def __post_init__(self) -> None:
        seeds = self.seeds
        if not seeds or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
            raise BadValue(f"seeds={seeds!r}: expected a non-empty list of distinct integers >= 0")
        if not all(self.settings):
            raise BadValue(f"settings={self.settings!r}: expected a list of config keys")
        known = variant_names()
        for name, variants in self.studies.items():
            if not variants:
                raise BadValue(f"studies.{name}={variants!r}: expected a non-empty list of variants")
            for v in variants:
                if v not in known:
                    raise BadValue(
                        f"studies.{name}: unknown variant {v!r} (conf/variant/: {', '.join(known)})"
                    )
        if self.dir is not None and not self.dir:
            raise BadValue(f"dir={self.dir!r}: expected a folder or null")


# The schema conf/ablate/default.yaml names first in its defaults list (`schema/ablate@_here_`).
ConfigStore.instance().store(group="ablate/schema", name="ablate", node=AblateCfg)


@dataclass
class Plan:
    """What `ahc ablate` will launch."""

    sweep_dir: pathlib.Path
    fixed: list[str]  # overrides of every job
    axes: list[tuple[str, list[str]]]  # (key, values), the default first
    seeds: list[int]
    hydra: list[str]  # Hydra's overrides (launcher, its settings, the sweep folder)
    flags: list[str]
    settings: DictConfig  # the composed base config (ablate.*, report.*)

    @property
    def variants(self) -> list[list[str]]:
        return [list(c) for c in itertools.product(*([f"{k}={v}" for v in vals] for k, vals in self.axes))]

    def argv(self) -> list[str]:
        sweeps = [f"{k}={','.join(vals)}" for k, vals in self.axes]
        return [
            "-m",
            *self.flags,
            *self.fixed,
            *sweeps,
            f"seed={','.join(map(str, self.seeds))}",
            *self.hydra,
        ]


def _parse(override: str):
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        return OverridesParser.create().parse_override(override)
    except Exception as exc:
        raise ConfigError(one_line(exc)) from None


def _matches(key: str, prefixes) -> bool:
    return any(key == p or key.startswith(f"{p}.") or key.startswith(f"{p}/") for p in prefixes)


def _as_override(value) -> str:
    """A config value written back as a Hydra override value."""
    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value, resolve=True)
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list):
        return "[" + ",".join(_as_override(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ",".join(f"{k}:{_as_override(v)}" for k, v in value.items()) + "}"
    if isinstance(value, str):
        return value if value.replace("_", "").replace("-", "").replace(".", "").isalnum() else repr(value)
    return repr(value)


def _same(key: str, a: str, b: str) -> bool:
    """Do two override values mean the same (``1`` and ``1.0`` are different strings, one value)?"""
    if a == b:
        return True
    pa, pb = _parse(f"{key}={a}"), _parse(f"{key}={b}")
    return pa.value() == pb.value()


def plan(args: Sequence[str], *, now: datetime.datetime | None = None) -> Plan:
    """Sort the command line into settings, axes, seeds and Hydra overrides; validate every job."""
    flags, overrides = split_args(args)
    flags = [f for f in flags if f not in ("-m", "--multirun")]
    words = [o for o in overrides if "=" not in o and not o.startswith("~")]
    overrides = [o for o in overrides if o not in words]
    hydra = [o for o in overrides if _parse(o).key_or_group.startswith("hydra")]
    rest = [o for o in overrides if o not in hydra]

    # The settings list, studies and seeds are config: compose them with the user's ablate.*.
    own = [o for o in rest if _parse(o).key_or_group.startswith("ablate.")]
    settings_keys = list(compose(default_experiment(own)).ablate.settings)
    fixed, swept = [], []
    for o in rest:
        p = _parse(o)
        key = p.key_or_group
        if key == "seed":
            raise ConfigError(f"{o}: the seeds of an ablation are ablate.seeds (e.g. ablate.seeds=[0,1,2])")
        if _matches(key, settings_keys):
            if p.is_sweep_override():
                raise ConfigError(
                    f"{o}: {key} is a setting every job shares (ablate.settings); give it one value "
                    "(or sweep it with `ahc train -m`)"
                )
            fixed.append(o)
        else:
            swept.append(p)
    fixed = default_experiment(fixed)
    base = compose(fixed)
    studies = base.ablate.studies
    for w in words:
        if w not in studies:
            known = ", ".join(studies) or "none"
            raise ConfigError(f"{w}: not a study (ablate.studies: {known}) nor a key=value override")
        swept.append(_parse(f"variant={','.join(studies[w])}"))

    hydra_base = compose_with_hydra([*fixed, *hydra])
    choices = {str(k): str(v) for k, v in hydra_base.hydra.runtime.choices.items()}
    axes: list[tuple[str, list[str]]] = []
    for p in swept:
        key = p.key_or_group
        if p.is_delete():
            raise ConfigError(
                f"{p.input_line}: a deletion is not a variant; name the value to compare instead"
            )
        values = list(p.sweep_string_iterator()) if p.is_sweep_override() else [p.get_value_element_as_str()]
        if key in choices:
            default = choices[key]
        else:
            found = OmegaConf.select(base, key, default=_ABSENT)
            if found is _ABSENT or p.is_add():
                raise ConfigError(
                    f"{p.input_line}: {key} is not in the default config, so there is no default to compare with"
                )
            default = _as_override(found)
        if any(k == key for k, _ in axes):
            raise ConfigError(f"{p.input_line}: {key} is named twice (a study and an override?)")
        merged = [default]
        for v in values:
            if not any(_same(key, v, m) for m in merged):
                merged.append(v)
        axes.append((key, merged))

    seeds = [int(s) for s in base.ablate.seeds]
    root = pathlib.Path(
        base.ablate.dir
        or pathlib.Path(str(base.run_root)) / (now or datetime.datetime.now()).strftime(SWEEP_DIR_FORMAT)
    )
    if root.exists() and any(q.name != LOCK for q in root.iterdir()):
        raise ConfigError(f"{root}: the sweep folder already holds files; choose another ablate.dir")
    exclude = [*hydra_base.hydra.job.config.override_dirname.exclude_keys]
    exclude += [_parse(o).key_or_group for o in fixed if _parse(o).key_or_group not in exclude]
    sweep = [
        f"hydra.sweep.dir={root}",
        f"hydra.job.config.override_dirname.exclude_keys=[{','.join(exclude)}]",
    ]
    result = Plan(root, fixed, axes, seeds, [*hydra, *sweep], flags, base)
    _validate(result)
    return result


_ABSENT = object()


def _validate(p: Plan) -> None:
    """Compose every job: each variant with the first seed, each seed with the first variant
    (a seed only sets ``seed``), and Hydra's config with the launcher overrides."""
    for combo in p.variants:
        compose([*p.fixed, *combo, f"seed={p.seeds[0]}"])
    for seed in p.seeds[1:]:
        compose([*p.fixed, *p.variants[0], f"seed={seed}"])
    compose_with_hydra([*p.fixed, *p.variants[0], *p.hydra])


def print_plan(p: Plan, console) -> None:
    from rich.markup import escape
    from rich.table import Table

    n, s = len(p.variants), len(p.seeds)
    console.print(
        f"[bold]ahc ablate[/bold]: {n} variant(s) × {s} seed(s) = {n * s} job(s) in {p.sweep_dir}/",
        soft_wrap=True,
    )
    t = Table()
    t.add_column("variant", justify="right")
    t.add_column("overrides")
    for i, combo in enumerate(p.variants):
        t.add_row(str(i), escape(" ".join(combo)) or "(the default)")
    console.print(t)
    console.print(f"seeds {p.seeds}; every job: {' '.join(p.fixed)}", soft_wrap=True, markup=False)


def launch_ablate(args: Sequence[str]) -> None:
    """Plan, validate, run the multirun, report; exit 1 if a job failed."""
    from rich.console import Console

    console = Console()
    p = plan(args)
    if any(f in p.flags for f in INFORMATIONAL):
        # Hydra takes no -m with --cfg/--info: show the first job (the default variant, first seed).
        _run_hydra([*p.flags, *p.fixed, *p.variants[0], f"seed={p.seeds[0]}", *p.hydra])
        return
    # Before the sweep folder exists: it can be written, and every variant runs on this machine.
    check_machine(
        [compose([*p.fixed, *combo, f"seed={p.seeds[0]}"]) for combo in p.variants],
        # The preset, for a GPU preset on a CPU (excluded from the job folders' names).
        [*(o for o in p.fixed if o.split("=", 1)[0] == "experiment"), f"hydra.sweep.dir={p.sweep_dir}"],
        multirun=True,
        resume=False,
    )
    # The sweep folder is this command's (a name of ablate.dir=null taken already in the same
    # second gets a suffix); each job then locks its own folder.
    folder, lock = claim_new_folder(
        p.sweep_dir, "ahc ablate", suffix=p.settings.ablate.dir is None, sweep=True
    )
    if folder != p.sweep_dir:
        p.sweep_dir = folder
        p.hydra = [o for o in p.hydra if not o.startswith("hydra.sweep.dir=")] + [f"hydra.sweep.dir={folder}"]
    print_plan(p, console)
    with lock:
        _run_hydra(p.argv())
    failed = failures(
        p.sweep_dir, expected=len(p.variants) * len(p.seeds), evaluated=bool(p.settings.ablate.evaluate)
    )
    # Here: pandas and matplotlib, which every config composed would import (this is a validator module).
    from ahc.report.build import build_report, print_summary

    try:
        print_summary(build_report(p.sweep_dir, ReportSettings.from_config(p.settings)), console)
    except AhcError as exc:
        console.print(f"report: {exc}", markup=False)
    if failed:
        console.print(f"[bold red]{len(failed)} job(s) failed[/bold red] in {p.sweep_dir}:")
        for name, reason in failed:
            console.print(f"  {name}: {reason}", soft_wrap=True, markup=False)
        raise SystemExit(EXIT_JOBS_FAILED)


def failures(sweep_dir: pathlib.Path, *, expected: int, evaluated: bool) -> list[tuple[str, str]]:
    """(job folder, reason) of each job that failed or did not finish."""
    jobs = sorted(d for d in sweep_dir.iterdir() if (d / ".hydra").is_dir()) if sweep_dir.is_dir() else []
    out = []
    for d in jobs:
        marker = d / FAILED_MARKER
        if marker.is_file():
            lines = marker.read_text(errors="replace").splitlines()
            out.append((d.name, lines[0] if lines else "failed"))
        elif not (d / "metrics.csv").is_file() or (evaluated and not (d / "eval" / "eval.json").is_file()):
            out.append((d.name, "did not finish (no FAILED marker: killed?)"))
    if len(jobs) < expected:
        out.append((str(sweep_dir), f"{expected - len(jobs)} of {expected} job(s) never started"))
    return out


def _job(cfg: DictConfig) -> None:
    """One job: train into Hydra's job folder, then evaluate; an exception becomes FAILED."""
    from hydra.core.hydra_config import HydraConfig

    out = pathlib.Path(HydraConfig.get().runtime.output_dir)
    try:
        # distributed=true: as ranks on this node's (or this job's) GPUs; a job that submitit
        # requeued after a pre-emption continues from its checkpoint.
        train_job(cfg, out, resume=requeued(out))
        if cfg.ablate.evaluate:
            # Here: the evaluator, which every config composed would import (this is a validator module).
            from ahc.eval.runner import evaluate

            evaluate(out)  # the job's config (eval.* included) is the run's saved config
    except Exception as exc:
        reason = str(exc) if isinstance(exc, AhcError) else f"{type(exc).__name__}: {one_line(exc)}"
        reason = reason.splitlines()[0] if reason.strip() else type(exc).__name__
        (out / FAILED_MARKER).write_text(f"{reason}\n\n{traceback.format_exc()}")
        log.error("job failed: %s", reason)


def _run_hydra(argv: Sequence[str]) -> None:
    import hydra

    @hydra.main(version_base="1.3", config_path="pkg://ahc.conf", config_name="config")
    def app(cfg) -> None:
        with requeue_when_stopped():
            _job(cfg)

    old = sys.argv
    sys.argv = ["ahc ablate", *argv]
    try:
        app()
    finally:
        sys.argv = old
