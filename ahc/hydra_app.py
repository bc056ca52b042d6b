"""Hydra entry points behind `ahc train` (and the sweeps of `ahc ablate`).

The Typer command hands its arguments to a real ``@hydra.main`` app, so every Hydra feature
works: ``-m`` multirun sweeps, ``--cfg job``, ``hydra/launcher=joblib|submitit_slurm``. Before
Hydra starts, the overrides are composed and validated here, so that a bad value is one line
and exit code 2 and no run folder is created for it.
"""

from __future__ import annotations

import itertools
import logging
import pathlib
import sys
from collections.abc import Sequence

from ahc.config import compose
from ahc.errors import AhcError, ConfigError, RunDirError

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
# Keys a resumed run must not take from its saved overrides (they are set anew).
RESUME_KEYS = ("resume", "hydra.run.dir")
# A sweep larger than this is validated on the first value of each swept key only.
MAX_VALIDATED_COMBINATIONS = 64


def split_args(args: Sequence[str]) -> tuple[list[str], list[str]]:
    """(Hydra flags with their values, overrides)."""
    flags, overrides = [], []
    it = iter(args)
    for a in it:
        if a in HYDRA_FLAGS_WITH_VALUE:
            flags += [a, next(it, "")]
        elif a in HYDRA_FLAGS or a.startswith("--"):
            flags.append(a)
        else:
            overrides.append(a)
    return flags, overrides


def default_experiment(overrides: Sequence[str]) -> list[str]:
    """Add ``experiment=quick`` (no CUDA) or ``experiment=paper`` (CUDA + MuJoCo Warp) unless the
    user chose one: the README's bare ``ahc train`` then does the right thing on either machine."""
    if any(o.split("=", 1)[0].lstrip("+~") == "experiment" for o in overrides):
        return list(overrides)
    return [*overrides, f"experiment={'paper' if _gpu_ready() else 'quick'}"]


def _gpu_ready() -> bool:
    try:
        import torch

        if not torch.cuda.is_available():
            return False
        import mujoco_warp  # noqa: F401
    except Exception:
        return False
    return True


def validate_overrides(overrides: Sequence[str], *, multirun: bool) -> None:
    """Compose (and validate) every job a sweep would run; raise one-line ConfigErrors."""
    if not multirun:
        compose(overrides)
        return
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        parsed = OverridesParser.create().parse_overrides(list(overrides))
    except Exception as exc:
        from ahc.config import one_line

        raise ConfigError(one_line(exc)) from None
    choices = []
    for o in parsed:
        if o.key_or_group.startswith("hydra"):
            continue
        if o.is_sweep_override():
            values = list(o.sweep_string_iterator())
            choices.append([f"{o.get_key_element()}={v}" for v in values])
        else:
            choices.append([o.input_line])
    combos = list(itertools.islice(itertools.product(*choices), MAX_VALIDATED_COMBINATIONS + 1))
    if len(combos) > MAX_VALIDATED_COMBINATIONS:
        combos = [tuple(c[0] for c in choices)]
    for combo in combos:
        compose(list(combo))


def resume_overrides(run_dir: str, extra: Sequence[str]) -> list[str]:
    """The overrides that recreate the run's config, writing into the same folder."""
    from omegaconf import OmegaConf

    from ahc.rundir import RunDir, load_checkpoint

    run = RunDir(run_dir)
    load_checkpoint(run)  # a missing or corrupt checkpoint fails here, before anything is written
    saved = run.hydra / "overrides.yaml"
    if not saved.is_file():
        raise RunDirError(f"{run.root}: no .hydra/overrides.yaml (not a run folder of ahc train)")
    try:
        previous = [str(o) for o in OmegaConf.load(saved)]
    except Exception:
        raise RunDirError(f"{saved}: unreadable") from None
    keep = [o for o in previous if o.split("=", 1)[0].lstrip("+~") not in RESUME_KEYS]
    root = str(pathlib.Path(run_dir).resolve())
    return [*keep, *extra, f"resume={root}", f"hydra.run.dir={root}"]


def launch(argv: Sequence[str]) -> None:
    """Validate, then run the Hydra app with ``argv`` as its command line."""
    flags, overrides = split_args(argv)
    multirun = "-m" in flags or "--multirun" in flags
    resume = [o for o in overrides if o.startswith("resume=")]
    if resume:
        if multirun:
            raise ConfigError("resume=RUN continues one run: drop -m/--multirun")
        run_dir = resume[-1].split("=", 1)[1]
        if not run_dir or run_dir in ("null", "None"):
            raise ConfigError("resume= needs a run folder: ahc train resume=runs/<run>")
        overrides = resume_overrides(run_dir, [o for o in overrides if not o.startswith("resume=")])
    else:
        overrides = default_experiment(overrides)
    informational = any(f in flags for f in ("--cfg", "-c", "--info", "-i", "--help", "-h", "--hydra-help"))
    if not informational:
        validate_overrides([o for o in overrides if not o.startswith("hydra.run.dir=")], multirun=multirun)
    old_argv = sys.argv
    sys.argv = ["ahc train", *flags, *overrides]
    try:
        _train_app()
    finally:
        sys.argv = old_argv


def _job(cfg) -> None:
    """One Hydra job: train into Hydra's output folder (or continue ``resume=RUN``)."""
    from hydra.core.hydra_config import HydraConfig

    from ahc.rundir import RunDir
    from ahc.training import Trainer

    out = pathlib.Path(HydraConfig.get().runtime.output_dir)
    Trainer(cfg, RunDir(out)).train(resume=cfg.get("resume") is not None)


def _make_app():
    import hydra

    @hydra.main(version_base="1.3", config_path="pkg://ahc.conf", config_name="config")
    def app(cfg) -> None:
        try:
            _job(cfg)
        except AhcError as exc:
            # One line for the user (and train.log); Hydra would print a traceback otherwise.
            log.error("%s", exc)
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)

    return app


def _train_app() -> None:
    _make_app()()
