"""Hydra entry points behind `ahc train` (and the sweeps of `ahc ablate`).

The Typer command hands its arguments to a real ``@hydra.main`` app, so every Hydra feature
works: ``-m`` multirun sweeps, ``--cfg job``, ``hydra/launcher=joblib|submitit_slurm``. Before
Hydra starts, the overrides are composed and validated here, so that a bad value is one line
and exit code 2 and no run folder is created for it.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import os
import pathlib
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, cast

from ahc import (
    actuator_record,
    distributed,
    fingerprint,
    launch,
    preflight,
    sweep,  # noqa: F401  (registers joblib_gpu's n_jobs resolver)
)
from ahc.config import CONFIG_MODULE, CONFIG_NAME, compose, missing_key_message, one_line, resolved
from ahc.errors import AhcError, ConfigError, RunDirError, WriteError, os_error
from ahc.rundir import (
    RunDir,
    RunInUse,
    RunLock,
    claim_new_folder,
    find_checkpoint,
    held_for_this_rank,
    metrics_upto,
    remove_stub,
)
from ahc.stop_signals import Interrupted

if TYPE_CHECKING:
    from hydra.core.override_parser.types import Override

log = logging.getLogger("ahc")

# Hydra's own command-line flags (everything else is an override).
HYDRA_FLAGS_WITH_VALUE = {
    "--cfg",
    "-c",
    "--package",
    "-p",
    "--config-path",
    "-cp",
    "--config-name",
    "-cn",
    "--config-dir",
    "-cd",
    "--experimental-rerun",
}
HYDRA_FLAGS = {
    "-m",
    "--multirun",
    "--resolve",
    "--info",
    "-i",
    "--hydra-help",
    "--help",
    "-h",
    "--run",
    "-r",
    "--shell-completion",
    "-sc",
}
# Keys a resumed run must not take from its saved overrides (they are set anew, or, like the
# time limit of one slot, belong to the command that named them).
RESUME_KEYS = ("resume", "hydra.run.dir", "train.time_limit_s")
# A sweep larger than this is validated on the first value of each swept key only.
MAX_VALIDATED_COMBINATIONS = 64


# `--info` takes an optional value; without one it is Hydra's `all` (an override after a bare
# `--info` would otherwise be read as its value).
INFO_FLAGS = ("--info", "-i")
INFO_CHOICES = ("all", "config", "defaults", "defaults-tree", "plugins", "searchpath")
# Flags that print something and exit: no job runs.
INFORMATIONAL = ("--cfg", "-c", "--info", "-i", "--help", "-h", "--hydra-help")


def split_args(args: Sequence[str]) -> tuple[list[str], list[str]]:
    """(Hydra flags with their values, overrides)."""
    flags, overrides = [], []
    args = list(args)
    i = 0
    while i < len(args):
        a = args[i]
        if a in HYDRA_FLAGS_WITH_VALUE:
            flags += [a, args[i + 1] if i + 1 < len(args) else ""]
            i += 1
        elif a in INFO_FLAGS:
            has_value = i + 1 < len(args) and args[i + 1] in INFO_CHOICES
            flags += [a, args[i + 1] if has_value else "all"]
            i += has_value
        elif a in HYDRA_FLAGS or a.startswith("--"):
            flags.append(a)
        else:
            overrides.append(a)
        i += 1
    return flags, overrides


# Why the job runs the preset it runs, for its first lines (an environment variable reaches the
# job in a launcher's worker process or a Slurm job too).
PRESET_REASON = "AHC_PRESET_REASON"


def default_experiment(overrides: Sequence[str]) -> list[str]:
    """Add ``experiment=quick`` (no CUDA) or ``experiment=paper`` (CUDA + MuJoCo Warp) unless the
    user chose one: the README's bare ``ahc train`` then does the right thing on either machine."""
    if any(o.split("=", 1)[0].lstrip("+~") == "experiment" for o in overrides):
        os.environ[PRESET_REASON] = "named on the command line"
        return list(overrides)
    missing = _gpu_missing()
    if missing:
        os.environ[PRESET_REASON] = (
            f"picked for the CPU: {missing}; experiment=paper needs CUDA and MuJoCo Warp"
        )
    else:
        os.environ[PRESET_REASON] = "picked for the GPU: CUDA and MuJoCo Warp are here"
    return [*overrides, f"experiment={'quick' if missing else 'paper'}"]


def _gpu_missing() -> str | None:
    """What this machine lacks for experiment=paper, or None."""
    try:
        import torch

        if not torch.cuda.is_available():
            return "no CUDA device"
        import mujoco_warp  # noqa: F401
    except Exception:
        return "no MuJoCo Warp"
    return None


def validate_overrides(overrides: Sequence[str], *, multirun: bool) -> list:
    """Compose (and validate) every job a sweep would run (returned); raise one-line ConfigErrors."""
    if not multirun:
        return [compose(overrides)]
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        parsed = OverridesParser.create().parse_overrides(list(overrides))
    except Exception as exc:
        raise ConfigError(one_line(exc)) from None
    choices = []
    for o in parsed:
        if o.key_or_group.startswith("hydra"):
            continue
        if o.is_sweep_override():
            values = list(o.sweep_string_iterator())
            choices.append([f"{o.get_key_element()}={v}" for v in values])
        else:
            choices.append([_given(o)])
    combos = list(itertools.islice(itertools.product(*choices), MAX_VALIDATED_COMBINATIONS + 1))
    if len(combos) > MAX_VALIDATED_COMBINATIONS:
        combos = [tuple(c[0] for c in choices)]
    return [compose(list(combo)) for combo in combos]


def resume_overrides(run_dir: str, extra: Sequence[str]) -> tuple[list[str], pathlib.Path, dict]:
    """The overrides that recreate the run's config, writing into the same folder; and the
    checkpoint it resumes from (its path and content)."""
    from omegaconf import OmegaConf

    run = RunDir(run_dir)
    # A missing or damaged checkpoint fails here, before anything is written (the trainer says
    # which one it resumes from, if not latest.pt).
    path, ckpt = find_checkpoint(run, quiet=True)
    ranks = int(ckpt.get("world_size", 1))
    saved = run.hydra / "overrides.yaml"
    if not saved.is_file():
        raise RunDirError(f"{run.root}: no .hydra/overrides.yaml (not a run folder of ahc train)")
    try:
        previous = [str(o) for o in OmegaConf.load(saved)]
    except Exception:
        raise RunDirError(f"{saved}: unreadable") from None
    keep = [o for o in previous if o.split("=", 1)[0].lstrip("+~") not in RESUME_KEYS]
    # A run trained by K ranks under torchrun resumes as K ranks (started here), unless this
    # process is a rank already or the command line says otherwise.
    ranks_again = []
    if ranks > 1 and not launch.launched() and not _names([*keep, *extra], ("distributed",)):
        ranks_again = ["distributed=true", f"nproc_per_node={ranks}"]
    root = str(pathlib.Path(run_dir).resolve())
    return [*keep, *ranks_again, *extra, f"resume={root}", f"hydra.run.dir={root}"], path, ckpt


def check_resume(run_dir: str, path: pathlib.Path, ckpt: dict, cfg) -> None:
    """Before anything of the run is rewritten: its checkpoint fits the config it resumes with
    (:func:`ahc.fingerprint.check`), metrics.csv holds every row up to the checkpoint, and an
    actuator network is the file the run trained with (:mod:`ahc.actuator_record`)."""
    fingerprint.check(ckpt, cfg, path=path, ranks=launch.planned_ranks(cfg, count_gpus=True), resume=True)
    metrics_upto(RunDir(run_dir).metrics, int(ckpt["iteration"]))
    actuator_record.check(run_dir, cfg.actuator, explicit=False)  # the same file, wherever it lies now


def launch_train(argv: Sequence[str]) -> None:
    """Validate, claim the run folder, then run the Hydra app with ``argv`` as its command line."""
    flags, overrides = split_args(argv)
    if "--shell-completion" in flags or "-sc" in flags:
        raise ConfigError("Hydra's --shell-completion does not apply to ahc: use `ahc --install-completion`")
    if "--hydra-help" in flags:
        # Hydra's own help composes Hydra's config alone: no override of ours applies to it.
        _run_hydra(flags, [])
        return
    multirun = "-m" in flags or "--multirun" in flags
    resume = [o for o in overrides if o.startswith("resume=")]
    if resume:
        if multirun:
            raise ConfigError("resume=RUN continues one run: drop -m/--multirun")
        run_dir = resume[-1].split("=", 1)[1]
        if not run_dir or run_dir in ("null", "None"):
            raise ConfigError("resume= needs a run folder: ahc train resume=runs/<run>")
        overrides, ckpt_path, ckpt = resume_overrides(
            run_dir, [o for o in overrides if not o.startswith("resume=")]
        )
    else:
        overrides = default_experiment(overrides)
    if any(f in flags for f in INFORMATIONAL):
        if not multirun:  # a bad override is one line here too, not Hydra's traceback
            compose_with_hydra(overrides)
        _run_hydra(flags, overrides)
        if launch.launched():
            launch.exit_rank()
        return
    configs = validate_overrides(
        [o for o in overrides if not o.startswith("hydra.run.dir=")], multirun=multirun
    )
    if multirun and launch.launched():
        raise ConfigError(
            "-m under torchrun: one training per torchrun; sweep with distributed=true and "
            "hydra/launcher=joblib_gpu or slurm_gpu instead"
        )
    if not multirun and not launch.launched() and _names(overrides, ("distributed", "nproc_per_node")):
        _check_spawn(overrides)
    if multirun and any(o.startswith("hydra/launcher=") for o in overrides):
        _check_launcher(overrides)
    check_machine(configs, overrides, multirun=multirun, resume=bool(resume))
    if resume:
        check_resume(run_dir, ckpt_path, ckpt, configs[0])
        del ckpt
    if launch.launched():
        # The folder is rank 0's to claim; every rank learns it (or the reason it is refused).
        try:
            _run_hydra(flags, rank_overrides(overrides, resume=bool(resume)))
        finally:
            while _RANK_LOCKS:  # before exit_rank's os._exit, which would leave the lock file
                _RANK_LOCKS.pop().release()
        launch.exit_rank()
        return
    overrides, lock, created = own_run_folder(overrides, resume=bool(resume), multirun=multirun)
    with lock:
        try:
            _run_hydra(flags, overrides)
        except BaseException:
            if created is not None and not multirun:
                remove_stub(created)  # a start that failed before the trainer could say why
            raise


def own_run_folder(overrides: Sequence[str], *, resume: bool, multirun: bool):
    """Make this process the one writer of the folder the command writes (the run's; a sweep's
    for ``-m``), before Hydra writes anything into it: (the overrides, naming the folder; its
    :class:`~ahc.rundir.RunLock`; the folder if this call created it, else None).

    Resuming locks the run. A new run's folder, if named by the user (``hydra.run.dir=PATH``),
    must not hold a run already; if named by its template (a timestamp), a name taken already
    gets a suffix (:func:`~ahc.rundir.claim_new_folder`). A refusal is one line, nothing written.
    """
    key = "hydra.sweep.dir" if multirun else "hydra.run.dir"
    given = [o for o in overrides if o.startswith(f"{key}=")]
    value = _override_value(given[-1]) if given else None
    if value is not None and held_for_this_rank(value):
        return list(overrides), RunLock.acquire(value, "ahc train"), None
    if resume:
        assert value is not None  # resume_overrides names the run's folder
        return list(overrides), RunLock.acquire(value, "ahc train (resume)"), None
    if value is not None and "${" not in value:
        existed = pathlib.Path(value).exists()
        folder, lock = claim_new_folder(value, "ahc train", suffix=False, sweep=multirun)
        return list(overrides), lock, None if existed else folder
    job = _one_job(overrides, lambda values: next(iter(values))) if multirun else list(overrides)
    from omegaconf import OmegaConf

    template = str(OmegaConf.select(compose_with_hydra(job), key))
    folder, lock = claim_new_folder(template, "ahc train", suffix=True, sweep=multirun)
    rest = [o for o in overrides if not o.startswith(f"{key}=")]
    return [*rest, f"{key}={launch.quote(str(folder))}"], lock, folder


def _override_value(override: str) -> str:
    """The value of ``key=value`` as Hydra reads it (quotes removed)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        (parsed,) = OverridesParser.create().parse_overrides([override])
    except Exception as exc:
        raise ConfigError(one_line(exc)) from None
    value = parsed.value()
    if isinstance(value, bool) or not isinstance(value, str | int | float) or not str(value).strip():
        raise ConfigError(f"{override}: expected a folder")
    return str(value)


def _run_hydra(flags: Sequence[str], overrides: Sequence[str]) -> None:
    old_argv, old_full = sys.argv, os.environ.get("HYDRA_FULL_ERROR")
    sys.argv = ["ahc train", *flags, *overrides]
    # Hydra prints what its job raised as a traceback and exits 1; raised instead, an OSError of
    # Hydra's own writes (.hydra/ on a full disk) becomes one line (ahc.cli.main).
    os.environ["HYDRA_FULL_ERROR"] = "1"
    try:
        _train_app()
    except OSError as exc:
        out = _remove_stub_of(exc)
        if exc.filename is None and out:
            raise WriteError(f"{out}: cannot write ({exc.strerror or exc})") from None
        raise
    finally:
        sys.argv = old_argv
        if old_full is None:
            os.environ.pop("HYDRA_FULL_ERROR", None)
        else:
            os.environ["HYDRA_FULL_ERROR"] = old_full


def _remove_stub_of(exc: OSError) -> str | None:
    """The job folder that Hydra began and could not finish (``exc`` raised while it wrote
    ``.hydra/``): removed where it holds nothing of a run (:func:`ahc.rundir.remove_stub`)."""
    # Hydra has reset its HydraConfig by now; the folder is its run_job's local `output_dir`.
    tb, out = exc.__traceback__, None
    while tb is not None:
        if tb.tb_frame.f_code.co_name == "run_job":
            out = tb.tb_frame.f_locals.get("output_dir")
        tb = tb.tb_next
    if out and distributed.is_main():
        remove_stub(out)
    return out


def check_machine(configs: Sequence, overrides: Sequence[str], *, multirun: bool, resume: bool) -> None:
    """Before Hydra makes a folder: the output folder is writable and every job's config can run
    on this machine (:mod:`ahc.preflight`; each distinct set of needs checked once)."""
    key = "hydra.sweep.dir" if multirun else "hydra.run.dir"
    given = [o.split("=", 1)[1] for o in overrides if o.startswith(f"{key}=")]
    if given:  # a value that names no folder (empty, null, a list): one line before Hydra's
        _override_value(f"{key}={given[-1]}")
    if given and "${" not in given[-1]:
        label = f"{key}={given[-1]}" if not resume else f"resume={given[-1]}"
    else:
        label = f"run_root={configs[0].run_root}"
    # The folder as Hydra will name it (its interpolations resolved: one line where they do not).
    if multirun:
        out = _check_job_folder_names(overrides)
    else:  # resume=, or hydra.run.dir= a folder that exists: its folders too
        out = _output_dir(overrides, key)
        preflight.run_folder(out, label)
    seen = set()
    for cfg in configs:
        needs = (
            str(cfg.device),
            str(cfg.sim.name),
            str(cfg.sim.get("device", "")),
            str(cfg.robot.model.get("robot", cfg.robot.model.source)),
            str(cfg.get("logger", {}).get("name", "")),
        )
        if needs not in seen:
            seen.add(needs)
            try:
                preflight.environment(cfg)
            except ConfigError as exc:
                raise ConfigError(gpu_preset_message(str(exc), overrides)) from None
        preflight.check_training_memory(cfg)
        preflight.disk_space(cfg, out, label)


# Presets sized for a GPU (conf/experiment/): on a CPU their envs and iterations never finish.
GPU_PRESETS = ("paper", "study")


def gpu_preset_message(message: str, overrides: Sequence[str]) -> str:
    """A machine check that failed for a GPU preset named on the command line: the way out is
    the CPU preset, not the CPU simulator at the GPU preset's size."""
    named = [o.split("=", 1)[1] for o in overrides if o.lstrip("+~").split("=", 1)[0] == "experiment"]
    if not named or named[-1] not in GPU_PRESETS or not any(w in message for w in ("CUDA", "Warp")):
        return message
    lacks = "no CUDA device" if "CUDA" in message else "no MuJoCo Warp"
    return (
        f"experiment={named[-1]} is sized for a GPU (sim=warp on CUDA) and this machine has {lacks}: "
        "use experiment=quick (256 envs on the CPU), or leave experiment out and ahc picks it"
    )


# A folder name's limit on Linux and macOS file systems (ext4, xfs, btrfs, apfs): 255 bytes.
NAME_MAX = 255


def _given(o: Override) -> str:
    """An override as given on the command line (the parser sets it on each it returns)."""
    assert o.input_line is not None
    return o.input_line


def _one_job(overrides: Sequence[str], pick) -> list[str]:
    """The overrides of one job of a sweep: each sweep override's value chosen by ``pick``
    from its values (an iterator of strings), the other overrides as given."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        parsed = OverridesParser.create().parse_overrides(list(overrides))
    except Exception as exc:
        raise ConfigError(one_line(exc)) from None
    return [
        f"{o.get_key_element()}={pick(o.sweep_string_iterator())}" if o.is_sweep_override() else _given(o)
        for o in parsed
    ]


def _output_dir(overrides: Sequence[str], key: str = "hydra.run.dir") -> str:
    """``key`` (a Hydra output folder) as the job resolves it."""
    return str(resolved(compose_with_hydra(overrides), key))


def _check_job_folder_names(overrides: Sequence[str]) -> str:
    """A sweep job's folder is named after its overrides (``hydra.sweep.subdir``); past the file
    system's limit on a name, every job would fail as it starts. Checked on the longest values,
    with the sweep folder (which must be writable)."""
    from omegaconf import OmegaConf, open_dict

    cfg = compose_with_hydra(_one_job(overrides, lambda values: max(values, key=len)))
    with open_dict(cfg):
        cfg.hydra.job.num = 0
    sweep_dir = str(resolved(cfg, "hydra.sweep.dir"))
    subdir = str(resolved(cfg, "hydra.sweep.subdir"))
    given = [o.split("=", 1)[1] for o in overrides if o.startswith("hydra.sweep.dir=")]
    label = f"hydra.sweep.dir={given[-1]}" if given else f"run_root={cfg.run_root}"
    preflight.writable(sweep_dir, label)
    for part in pathlib.PurePath(subdir).parts:
        if len(part.encode()) > NAME_MAX:
            raise ConfigError(
                f"hydra.sweep.subdir: a job folder would be named with {len(part.encode())} characters, "
                f"over the {NAME_MAX} a file system allows (name the job folders by number: "
                "hydra.sweep.subdir=\\${hydra.job.num})"
            )
    preflight.fits(pathlib.Path(sweep_dir, subdir), label)
    sweep_cfg = cast(dict, OmegaConf.to_container(cfg.hydra.sweep, resolve=False))  # of a DictConfig: a dict
    template = str(sweep_cfg.get("subdir"))
    if not any(k in template for k in ("hydra.job.num", "hydra.job.id")):
        _check_job_folders_distinct(overrides)
    return sweep_dir


def _check_job_folders_distinct(overrides: Sequence[str]) -> None:
    """Two jobs of a sweep named alike by ``hydra.sweep.subdir`` would train into one folder (the
    second one refused only after Hydra rewrote the first one's .hydra/): refused before the
    sweep starts. The first MAX_VALIDATED_COMBINATIONS jobs are compared."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from omegaconf import OmegaConf, open_dict

    parsed = OverridesParser.create().parse_overrides(list(overrides))
    choices = [
        [f"{o.get_key_element()}={v}" for v in o.sweep_string_iterator()]
        if o.is_sweep_override()
        else [_given(o)]
        for o in parsed
    ]
    seen: dict[str, int] = {}
    for num, job in enumerate(itertools.islice(itertools.product(*choices), MAX_VALIDATED_COMBINATIONS)):
        cfg = compose_with_hydra(list(job))
        with open_dict(cfg):
            cfg.hydra.job.num = num
        subdir = str(OmegaConf.select(cfg, "hydra.sweep.subdir"))
        if subdir in seen:
            raise ConfigError(
                f"hydra.sweep.subdir: jobs {seen[subdir]} and {num} would both train into {subdir}/ "
                "(number the job folders: hydra.sweep.subdir=\\${hydra.job.num}_\\${hydra.job.override_dirname})"
            )
        seen[subdir] = num


def _names(overrides: Sequence[str], keys: Sequence[str]) -> bool:
    return any(o.split("=", 1)[0].lstrip("+~") in keys for o in overrides)


def _check_spawn(overrides: Sequence[str]) -> None:
    """``distributed=true`` outside torchrun: fail before Hydra makes a run folder when the ranks
    cannot be started (no GPU to count, env.num_envs not divisible by their number)."""
    cfg = compose([o for o in overrides if not o.startswith("hydra.")])
    if cfg.get("distributed"):
        launch.check_spawn(cfg)


# Rank 0's lock of the run folder, held while this rank trains (released in launch_train).
_RANK_LOCKS: list = []


def rank_overrides(overrides: Sequence[str], *, resume: bool = False) -> list[str]:
    """Under torchrun: one run folder for all ranks (rank 0 claims it, :func:`own_run_folder`,
    and sends its name, or why it is refused, to the others: no rank waits for a rank that
    stopped), and on ranks > 0 no ``.hydra/`` and no train.log (their log lines go to the
    console, warnings and errors only: ``hydra/job_logging=rank``)."""
    launch.init()
    rest = [o for o in overrides if not o.startswith("hydra.run.dir=")]
    run_dir = refused = None
    if distributed.is_main():
        try:
            claimed, lock, _ = own_run_folder(overrides, resume=resume, multirun=False)
            _RANK_LOCKS.append(lock)
            run_dir = [o for o in claimed if o.startswith("hydra.run.dir=")][-1].split("=", 1)[1]
        except AhcError as exc:
            refused = str(exc)
    run_dir, refused = distributed.broadcast_object((run_dir, refused))
    if refused is not None:
        raise RunDirError(refused)
    out = [*rest, f"hydra.run.dir={run_dir}"]
    if not distributed.is_main():
        out += ["hydra.output_subdir=null", "hydra/job_logging=rank"]
    return out


def _check_launcher(overrides: Sequence[str]) -> None:
    """Resolve the launcher's settings (e.g. joblib_gpu's n_jobs: the GPU slots) before the sweep
    starts, so that a launcher that cannot run is one error line."""
    from omegaconf import OmegaConf

    # The first job's values (the launcher's settings are the same for every job).
    cfg = compose_with_hydra(_one_job(overrides, lambda values: next(iter(values))))
    try:
        OmegaConf.to_container(cfg.hydra.launcher, resolve=True)
        OmegaConf.to_container(cfg.hydra.callbacks, resolve=True)
    except Exception as exc:
        cause: BaseException | None = exc
        while cause is not None and not isinstance(cause, ConfigError):
            cause = cause.__cause__ or cause.__context__
        raise ConfigError(str(cause) if cause is not None else one_line(exc)) from None


def compose_with_hydra(overrides: Sequence[str]):
    """Compose with Hydra's own config (launcher, sweep settings, run dir): checks ``hydra/…``
    overrides too (bad ones: one ConfigError line)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
            return hydra_compose(config_name=CONFIG_NAME, overrides=list(overrides), return_hydra_config=True)
    except Exception as exc:
        message = one_line(exc)
    finally:
        GlobalHydra.instance().clear()
    raise ConfigError(missing_launcher_message(message, overrides) or missing_key_message(message, overrides))


# Hydra's launchers that the `sweep` extra installs (conf/hydra/launcher's joblib_gpu and
# slurm_gpu extend the first and the second), by the package that brings them.
LAUNCHER_PACKAGES = {
    "joblib": "hydra-joblib-launcher",
    "submitit_slurm": "hydra-submitit-launcher",
    "submitit_local": "hydra-submitit-launcher",
}


def missing_launcher_message(message: str, overrides: Sequence[str]) -> str | None:
    """Hydra's "Could not find / load 'hydra/launcher/joblib'" when its plugin is not installed:
    the launcher asked for, the package and the extra that installs it; None otherwise."""
    missing = next((n for n in LAUNCHER_PACKAGES if f"'hydra/launcher/{n}'" in message), None)
    if missing is None:
        return None
    asked = [o.split("=", 1)[1] for o in overrides if o.lstrip("+~").startswith("hydra/launcher=")]
    name = asked[-1] if asked else missing
    return (
        f"hydra/launcher={name} needs Hydra's {missing} launcher, which is not installed: "
        f'pip install -e ".[sweep]" ({LAUNCHER_PACKAGES[missing]})'
    )


def train_job(cfg, out: pathlib.Path, *, resume: bool) -> None:
    """Train this Hydra job's ``cfg`` into ``out``: here, or, with ``distributed=true`` outside
    torchrun, as ``nproc_per_node`` ranks started on this node (:func:`ahc.launch.start_ranks`),
    which re-compose the job's overrides."""
    from hydra.core.hydra_config import HydraConfig

    # Here: torchrl and the simulator, which `ahc show` and a sweep's launching process never use.
    from ahc.training import run

    hc = HydraConfig.get()
    with own_job_folder(out, resume=resume):
        if launch.spawns(cfg):
            launch.start_ranks(cfg, out, resume=resume, overrides=[str(o) for o in hc.overrides.task])
        else:
            run(cfg, out, resume=resume, preset=hc.runtime.choices.get("experiment"))


def own_job_folder(out: pathlib.Path, *, resume: bool):
    """The lock of a job's folder while it trains (rank 0's; re-entrant where the command holds it
    already, :func:`own_run_folder`; a sweep's jobs take their own here). A new job's folder
    holding a run (two jobs of a sweep named alike) is refused: training would overwrite it."""
    if not distributed.is_main():
        return contextlib.nullcontext()
    lock = RunLock.acquire(out, "ahc train (resume)" if resume else "ahc train")
    run = RunDir(out)
    if not resume and (run.metrics.is_file() or run.has_checkpoint()):
        lock.release()
        raise RunDirError(
            f"{out}: holds a run already (metrics.csv, checkpoints/): a new job needs a new folder"
        )
    return lock


def _job(cfg) -> None:
    """One Hydra job: train into Hydra's output folder (or continue ``resume=RUN``).

    A bad input found only now (the checks before Hydra missed it) leaves no stub folder: what
    Hydra and the trainer made before the first iteration is removed again.
    """
    from hydra.core.hydra_config import HydraConfig

    out = pathlib.Path(HydraConfig.get().runtime.output_dir)
    resume = cfg.get("resume") is not None or requeued(out)
    try:
        with requeue_when_stopped():
            train_job(cfg, out, resume=resume)
    except AhcError as exc:
        if not resume and distributed.is_main() and not isinstance(exc, RunInUse):
            remove_stub(out)
        raise


def requeued(out: pathlib.Path) -> bool:
    """A job that submitit requeued after a pre-emption finds its own checkpoint in its folder."""
    return _in_submitit_job() and RunDir(out).has_checkpoint()


@contextlib.contextmanager
def requeue_when_stopped():
    """In a submitit job, a run stopped by a signal (its checkpoint written) is handed to
    submitit's pre-emption handler, which pickles the job again, requeues it (Slurm: scontrol
    requeue) and exits; the requeued job finds the checkpoint (:func:`requeued`) and resumes."""
    try:
        yield
    except Interrupted:
        if _in_submitit_job():
            import signal

            import submitit

            name = str(submitit.JobEnvironment.USR_SIG)
            usr = getattr(signal, name if name.startswith("SIG") else f"SIG{name}")
            handler = signal.getsignal(usr)
            if callable(handler):
                log.warning("requeueing the job through submitit; it resumes from its checkpoint")
                handler(usr, None)  # exits
        raise


def _in_submitit_job() -> bool:
    if "submitit" not in sys.modules:  # the launcher imported it in the job's process
        return False
    import submitit

    try:
        submitit.JobEnvironment()
    except RuntimeError:
        return False
    return True


def _make_app():
    import hydra

    @hydra.main(version_base="1.3", config_path="pkg://ahc.conf", config_name="config")
    def app(cfg) -> None:
        # A log line that cannot be written (train.log on a full disk) must not print a
        # traceback of its own: the write that failed ends the run with one line.
        logging.raiseExceptions = False
        quiet_writer_threads()
        try:
            _job(cfg)
        except launch.RanksFailed as exc:
            # Each failed rank has printed its own error line already.
            log.error("%s", exc)
            sys.exit(exc.exit_code)
        except (AhcError, OSError) as exc:
            # One line for the user; Hydra would print a traceback otherwise. An OSError is the
            # machine refusing a file (a full disk, a read-only folder), not a bug.
            line = f"error: {os_error(exc) if isinstance(exc, OSError) else exc}"
            log_to_file(line)
            print(line, file=sys.stderr)
            sys.exit(2)

    return app


def quiet_writer_threads() -> None:
    """A logger's writer thread (TensorBoard's) that hits a full disk prints its traceback and
    dies; the main thread's next write raises the same OSError, which ends the run in one line.
    So an OSError in a thread prints nothing; anything else as Python would."""
    import threading

    default = threading.excepthook

    def hook(args) -> None:
        if not issubclass(args.exc_type, OSError):
            default(args)

    threading.excepthook = hook


def log_to_file(message: str) -> None:
    """An error line into train.log only: the terminal gets it once, on stderr."""
    record = log.makeRecord(log.name, logging.ERROR, __file__, 0, message, (), None)
    for handler in logging.getLogger().handlers:
        if isinstance(handler, logging.FileHandler):
            handler.handle(record)


def _train_app() -> None:
    _make_app()()
