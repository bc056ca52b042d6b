"""The run's scalar logger: TorchRL's (``torchrl.record.loggers``), picked by ``logger=`` (the dataclasses below).

metrics.csv keeps one flat column per quantity (what ``ahc report`` reads); a logger gets the
same numbers under grouped tags as the field logs them (legged_gym, rsl_rl): ``Episode/rew_<term>``
per reward term, ``Train/mean_reward``, ``Curriculum/…``, ``Perf/…``, ``Loss/…``.
"""

from __future__ import annotations

import importlib.util
import math
import pathlib
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Literal

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from ahc.config import BadValue, config_error, get
from ahc.errors import ConfigError, brief

# metrics.csv column -> tag. Columns not named here go by prefix (`rew_*`: Episode/, `payload_*`:
# Curriculum/), the rest under Train/.
TAGS = {
    "episode_return": "Episode/return",
    "episode_length": "Episode/length",
    "episodes": "Episode/count",
    "falls": "Episode/falls",
    "blowups": "Episode/blowups",
    "fall_rate": "Episode/fall_rate",
    "mean_reward": "Train/mean_reward",
    "mean_episode_length": "Train/mean_episode_length",
    "power": "Tracking/power_w",
    "vx_abs_err": "Tracking/vx_abs_err",
    "wz_abs_err": "Tracking/wz_abs_err",
    "active_area": "Curriculum/area",
    "max_vx": "Curriculum/max_vx",
    "policy_rating": "Curriculum/policy_rating",
    "mean_win_rate": "Curriculum/mean_win_rate",
    "matchups": "Curriculum/matchups",
    "payload_stage": "Curriculum/stage",
    "payload_advanced": "Curriculum/stage_advanced",
    "steps_per_s": "Perf/total_fps",
    "collect_s": "Perf/collection_time",
    "curriculum_s": "Perf/curriculum_time",
    "learn_s": "Perf/learning_time",
    "env_steps": "Perf/env_steps",
    "policy_loss": "Loss/surrogate",
    "value_loss": "Loss/value_function",
    "entropy": "Loss/entropy",
    "approx_kl": "Loss/approx_kl",
    "clip_fraction": "Loss/clip_fraction",
    "value_clip_fraction": "Loss/value_clip_fraction",
    "explained_variance": "Loss/explained_variance",
    "adaptation_mse": "Loss/adaptation_mse",
    "grad_norm": "Loss/grad_norm",
    "lr": "Loss/learning_rate",
    "action_std": "Policy/mean_noise_std",
}
PREFIXES = {"rew_": "Episode/", "payload_": "Curriculum/"}
Backend = Literal["tensorboard", "csv", "wandb", "mlflow", "none"]
BACKENDS = typing.get_args(Backend)
# The package each backend needs, and the pip extra that brings it.
PACKAGES = {"tensorboard": ("tensorboard", None), "wandb": ("wandb", "wandb"), "mlflow": ("mlflow", "mlflow")}


def tag(column: str) -> str:
    if column in TAGS:
        return TAGS[column]
    for prefix, group in PREFIXES.items():
        if column.startswith(prefix):
            return group + column
    return f"Train/{column}"


def grouped(row: Mapping[str, float]) -> dict[str, float]:
    """A metrics.csv row as ``{tag: value}``, finite numbers only (the iteration is the step)."""
    return {
        tag(k): float(v)
        for k, v in row.items()
        if k != "iteration" and isinstance(v, int | float) and math.isfinite(v)
    }


# --- the logger group: one dataclass per backend (Hydra structured configs, in its ConfigStore) ---


@dataclass
class LoggerCfg:
    """What every backend has: its name (logger=NAME picks it). metrics.csv (and train.log) are
    written whatever the logger."""

    name: Annotated[str, Backend] = MISSING


@dataclass
class TensorboardCfg(LoggerCfg):
    """Scalars of every iteration as TensorBoard events in RUN/tb/ (`tensorboard --logdir runs`),
    through TorchRL's TensorboardLogger, under the field's grouped tags (:data:`TAGS`)."""

    name: Annotated[str, Literal["tensorboard"]] = "tensorboard"


@dataclass
class CsvCfg(LoggerCfg):
    """TorchRL's CSVLogger: one `step,value` file per tag under RUN/csv/scalars/ (no extra package)."""

    name: Annotated[str, Literal["csv"]] = "csv"


@dataclass
class NoLoggerCfg(LoggerCfg):
    """No logger: metrics.csv (and train.log) only."""

    name: Annotated[str, Literal["none"]] = "none"


@dataclass
class WandbCfg(LoggerCfg):
    """Weights & Biases through TorchRL's WandbLogger (pip install -e ".[wandb]"); files in
    RUN/wandb/. A resumed run continues the same W&B run (its id is in the checkpoint)."""

    name: Annotated[str, Literal["wandb"]] = "wandb"
    project: str = "ahc"
    entity: str | None = None  # W&B team or user; null: the logged-in account's default entity
    # online: streams to the W&B server (after `wandb login`); offline: writes RUN/wandb/ only, no
    # network needed (`wandb sync RUN/wandb/offline-run-*` uploads it later).
    mode: Annotated[str, Literal["online", "offline"]] = "online"

    def __post_init__(self) -> None:
        _name(self, "project")
        if self.entity is not None and not self.entity:
            raise BadValue(f"entity={self.entity!r}: expected a W&B team or user, or null")


@dataclass
class MlflowCfg(LoggerCfg):
    """MLflow through TorchRL's MLFlowLogger (pip install -e ".[mlflow]"); the config goes in as the
    run's parameters. A resumed run starts a new MLflow run."""

    name: Annotated[str, Literal["mlflow"]] = "mlflow"
    # A tracking server (http://host:5000) or a database URI; null: RUN/mlflow.db, a local SQLite
    # store (MLflow >= 3.10 no longer takes a plain folder).
    tracking_uri: str | None = None
    experiment: str = "ahc"  # the MLflow experiment the runs are grouped under

    def __post_init__(self) -> None:
        if self.tracking_uri is not None and not self.tracking_uri:
            raise BadValue(f"tracking_uri={self.tracking_uri!r}: expected a tracking URI, or null")
        _name(self, "experiment")


def _name(cfg, key: str) -> None:
    v = get(cfg, key)
    if not isinstance(v, str) or not v.strip():
        raise config_error(cfg, f"{key}={v!r}: expected a non-empty name")


for _option in (TensorboardCfg, CsvCfg, WandbCfg, MlflowCfg, NoLoggerCfg):
    ConfigStore.instance().store(group="logger", name=_option.name, node=_option)


def require_backend(lcfg: DictConfig) -> None:
    """The logger's package is installed (checked before a run folder exists)."""
    name = str(lcfg.name)
    if name not in BACKENDS:
        raise ConfigError(f"logger.name={name!r}: must be one of {', '.join(BACKENDS)}")
    package, extra = PACKAGES.get(name, (None, None))
    if package and importlib.util.find_spec(package) is None:
        how = f'pip install -e ".[{extra}]"' if extra else f"pip install {package}"
        raise ConfigError(
            f"logger={name} needs the {package} package ({how}), or pick logger=tensorboard or csv"
        )
    if name == "wandb" and str(lcfg.mode) == "online":
        _wandb_credentials()


def _wandb_credentials() -> None:
    """Online W&B needs an API key; without a terminal wandb cannot ask for one and fails in the
    middle of the run's start. Found (or asked for) here, without a network round trip."""
    import wandb

    try:
        wandb.login(verify=False)
    except Exception as exc:
        raise ConfigError(
            f"logger=wandb: {brief(exc)} (or logger.mode=offline: files only, `wandb sync` later)"
        ) from None


def make_logger(cfg: DictConfig, run_root: pathlib.Path, *, resume_from: int | None, state: dict | None):
    """The TorchRL logger ``cfg.logger`` names, writing into the run folder (None: ``logger=none``).

    ``resume_from``: the checkpoint's iteration; what was logged after it is dropped where the
    backend allows (TensorBoard's purge_step, the CSV files), so resumed curves do not fold back.
    ``state``: the logger's entry of the checkpoint (W&B's run id: the resumed run continues it).
    """
    lcfg = cfg.logger
    name = str(lcfg.name)
    require_backend(lcfg)
    run_root = pathlib.Path(run_root)
    if name == "none":
        return None
    if name == "tensorboard":
        return _tensorboard_logger(str(run_root / "tb"), resume_from)
    if name == "csv":
        from torchrl.record.loggers import CSVLogger

        folder = run_root / "csv"
        if resume_from is not None:
            _purge_csv(folder, resume_from)
        return CSVLogger(exp_name="", log_dir=str(folder))
    if name == "wandb":
        from torchrl.record.loggers import WandbLogger

        saved = (state or {}).get("local", {}).get("id")
        logger = WandbLogger(
            exp_name=run_root.name,
            offline=str(lcfg.mode) == "offline",
            save_dir=str(run_root),
            id=saved,
            project=str(lcfg.project),
            entity=lcfg.entity,
            log_env_packages=False,
        )
        if saved is None:
            logger.log_hparams(OmegaConf.to_container(cfg, resolve=True))
        return logger
    from torchrl.record.loggers import MLFlowLogger

    uri = lcfg.tracking_uri or f"sqlite:///{(run_root / 'mlflow.db').absolute()}"
    logger = MLFlowLogger(exp_name=str(lcfg.experiment), tracking_uri=str(uri))
    logger.log_hparams(_flat(OmegaConf.to_container(cfg, resolve=True)))
    return logger


def logger_state(logger) -> dict | None:
    """What a checkpoint keeps of the logger: its identity (W&B's run id), not its history."""
    if logger is None:
        return None
    state = logger.state_dict()
    local = {k: v for k, v in state.get("local", {}).items() if k == "id"}
    return {"local": local} if local else None


def _tensorboard_logger(log_dir: str, resume_from: int | None):
    from torchrl.record.loggers import TensorboardLogger

    # SummaryWriter drops the events at steps >= purge_step: those after the checkpoint's.
    purge_step = None if resume_from is None else resume_from + 1

    class PurgingTensorboardLogger(TensorboardLogger):
        """TorchRL's TensorBoard logger writing into ``log_dir`` itself, with SummaryWriter's
        ``purge_step``: events after a resumed checkpoint's iteration are dropped."""

        def _create_experiment(self):
            from torch.utils.tensorboard import SummaryWriter

            return SummaryWriter(log_dir=self.log_dir, purge_step=purge_step)

    return PurgingTensorboardLogger(exp_name="", log_dir=log_dir)


def _purge_csv(folder: pathlib.Path, last: int) -> None:
    """CSVLogger's files are ``step,value`` lines: keep those up to ``last``."""
    for path in folder.rglob("*.csv"):
        lines = path.read_text().splitlines()
        kept = [ln for ln in lines if ln.count(",") == 1 and (step := _step(ln)) is not None and step <= last]
        path.write_text("".join(f"{ln}\n" for ln in kept))


def _step(line: str) -> int | None:
    try:
        return int(line.split(",", 1)[0])
    except ValueError:
        return None


def _flat(d, prefix: str = "") -> dict:
    """A nested config as ``{"a.b": value}``: MLflow's parameters are flat."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out
