"""Checks of the machine a command is about to use, made before it computes or writes anything.

A config can be valid and still not run here: its output folder is read-only, ``sim=warp`` asks
for CUDA on a CPU machine, the Menagerie model cannot be fetched offline, a logger's package is
missing. Each of these fails with one :class:`~ahc.errors.ConfigError` line at the start of
``ahc train`` / ``eval`` / ``export`` / ``report`` / ``ablate``, before a run folder exists or
an evaluation has run, instead of after minutes of work (or leaving a stub folder behind).
"""

from __future__ import annotations

import os
import pathlib
import tempfile

from omegaconf import DictConfig, OmegaConf

from ahc.envs.config import env_bytes
from ahc.envs.observations import OBS_DIM, PRIVILEGED_KEYS
from ahc.errors import ConfigError, brief
from ahc.eval.config import resolve_trials
from ahc.loggers import require_backend
from ahc.placement import resolve_device
from ahc.rl.config import learner_bytes, parameter_count

# Room a command needs below the folder it writes for the longest path it makes there: a run
# folder's `checkpoints/.iter_000000.pt.<random>.tmp`, `curriculum/…`, `eval/…` (under 64 bytes).
WRITE_DEPTH = 64


def fits(path: str | os.PathLike, label: str) -> pathlib.Path:
    """``path`` (absolute) if every name in it and the whole of it, with :data:`WRITE_DEPTH`
    below it, fit the file system's limits (NAME_MAX, PATH_MAX); else a one-line ConfigError."""
    target = pathlib.Path(path).expanduser().absolute()
    name_max, path_max = _limits(target)
    for part in target.parts:
        if len(part.encode()) > name_max:
            raise ConfigError(
                f"{label}: a folder name of {len(part.encode())} bytes ({part[:16]}…), over the "
                f"{name_max} the file system allows"
            )
    if len(str(target).encode()) + WRITE_DEPTH > path_max:
        raise ConfigError(
            f"{label}: a path of {len(str(target).encode())} bytes, too long for the files written "
            f"inside it (the file system allows {path_max} in all)"
        )
    return target


def _limits(target: pathlib.Path) -> tuple[int, int]:
    """(NAME_MAX, PATH_MAX) where ``target`` would be made: of its nearest existing ancestor."""
    probe = target
    while probe.parent != probe:
        try:
            if probe.is_dir():
                break
        except OSError:
            pass  # a name too long to stat is not there
        probe = probe.parent
    try:
        return os.pathconf(probe, "PC_NAME_MAX"), os.pathconf(probe, "PC_PATH_MAX")
    except (OSError, ValueError, AttributeError):  # no pathconf (Windows) or no answer
        return 255, 4096


def writable(path: str | os.PathLike, label: str) -> None:
    """``path`` is a folder this process can write into, or one it can create, and its path
    fits the file system (:func:`fits`).

    Probed by creating (and removing) an empty folder in ``path`` or in its nearest existing
    ancestor: permission bits do not tell of a read-only mount, or of root on /proc.
    """
    target = fits(path, label)
    probe = target
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError(f"{label}: {probe} is a file, not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".ahc-write-test-", dir=probe))
    except OSError as exc:
        where = "" if probe == target else f" (no folder can be made in {probe})"
        raise ConfigError(f"{label}: cannot write there: {exc.strerror}{where}") from None


# What `ahc train` writes into inside a run folder: ahc.rundir.RunDir's folders, the loggers'
# (tb/, csv/, wandb/) and Hydra's .hydra/; and the files it appends to in place.
RUN_FOLDERS = (".hydra", "checkpoints", "curriculum", "tb", "csv", "wandb")
RUN_APPENDED = ("train.log", "metrics.csv")


def run_folder(root: str | os.PathLike, label: str) -> None:
    """A run folder that training writes (continued with ``resume=``, or new): it and each of its
    folders that exist already can be written, and the files appended to, so that a read-only
    ``checkpoints/`` is found now, not at the first checkpoint after minutes of training."""
    root = pathlib.Path(root)
    writable(root, label)
    if not root.is_dir():
        return
    for name in RUN_FOLDERS:
        if (root / name).is_dir():
            writable(root / name, f"{label}: {name}/")
    for name in RUN_APPENDED:
        f = root / name
        if f.is_file() and not os.access(f, os.W_OK):
            raise ConfigError(f"{label}: cannot write {name} (read-only)")


# --- memory ---------------------------------------------------------------------------------

# Actions of the Go2 (ahc.envs.task.VelocityTask.num_actions: one PD target per joint).
NUM_ACTIONS = 12


def training_parts(cfg: DictConfig, num_envs: int) -> dict[str, int]:
    """Memory a training of ``num_envs`` envs needs, by what needs it and the keys that size it:
    the envs and their rollout, the networks with Adam, the gate's segment log (estimates
    measured on a CPU: ahc.envs.config.env_bytes, ahc.rl.config.learner_bytes)."""
    obs = OBS_DIM * int(cfg.env.history)
    networks = learner_bytes(cfg, 0, obs, len(PRIVILEGED_KEYS), NUM_ACTIONS)
    rollout = learner_bytes(cfg, num_envs, obs, len(PRIVILEGED_KEYS), NUM_ACTIONS) - networks
    return {
        f"env.num_envs={num_envs} × env.history={cfg.env.history}, algo.num_steps={cfg.algo.num_steps}": (
            env_bytes(cfg, num_envs) + rollout
        ),
        "algo.networks": networks,
        # float32 rows of 16 columns (ahc.curriculum.gate.SegmentLog)
        f"gate.log_segments={cfg.gate.log_segments}": 4 * 16 * (int(cfg.gate.log_segments) + 1),
    }


def memory(parts: dict[str, int], num_envs: int, device) -> None:
    """The ``parts`` (bytes by what needs them, the first per env) fit the memory free where the
    envs live (``device``), or a one-line ConfigError with the figures: the largest part named,
    and how many envs would fit."""
    need = sum(parts.values())
    have, where = available_memory(device)
    if have is None or need <= have:
        return
    label = max(parts, key=parts.__getitem__)
    envs = next(iter(parts.values()))
    per_env, fixed = envs / max(num_envs, 1), need - envs
    fit = int((have - fixed) // per_env) if per_env > 0 and have > fixed else 0
    said = [f"{k.split('=')[0]} {_size(v)}" for k, v in parts.items() if v]
    parts_said = f" ({', '.join(said)})" if len(said) > 1 else ""
    raise ConfigError(
        f"{label}: this run needs about {_size(need)} of memory{parts_said}, more than the "
        f"{_size(have)} {where}"
        + (f"; about {fit} envs would fit" if fit > 0 and label == next(iter(parts)) else "")
    )


def check_training_memory(cfg: DictConfig, device=None, num_envs: int | None = None) -> None:
    """The memory a training needs (:func:`training_parts`) against what is free on this machine
    (``device``: where the envs live; None: as the config places them, CPU placements only, so
    that no CUDA context is made before a launcher starts its workers)."""
    if device is None:
        device = resolve_device(cfg.get("device", "auto"), cfg.sim)
        if device.type == "cuda":
            return  # checked in the job, where CUDA is started anyway (ahc.training.run)
    n = int(cfg.env.num_envs if num_envs is None else num_envs)
    memory(training_parts(cfg, n), n, device)


# float32 numbers an evaluation records per env and step: v_x, v_y, power, v_x^cmd and its copy
# (ahc.eval.evaluator.Recording).
EVAL_RECORDED = 5


def check_eval_memory(cfg: DictConfig, names, device) -> None:
    """Each protocol's batch (conditions × trials envs, recorded for every step of its longest
    trial) against the memory free where it runs (``device``); the protocols run one by one."""
    dt = float(cfg.sim.dt) * int(cfg.sim.decimation)
    for name in names:
        pcfg = cfg.eval[name]
        conditions = 1
        for key in ("vx_cmd", "payloads_kg"):
            value = pcfg.get(key)
            conditions *= len(value) if OmegaConf.is_list(value) else 1
        n = conditions * resolve_trials(pcfg.trials, cfg, str(getattr(device, "type", device)))
        seconds = sum(float(v) for k, v in pcfg.items() if str(k).endswith("_s"))
        if "ramp_rate" in pcfg:  # max_speed ramps from vx_start to vx_stop first
            seconds += abs(float(pcfg.vx_stop) - float(pcfg.vx_start)) / float(pcfg.ramp_rate)
        steps = seconds / dt + 1
        trials = f"eval.{name}: {conditions} conditions × {n // conditions} trials"
        memory({trials: env_bytes(cfg, n) + int(4 * EVAL_RECORDED * steps * n)}, n, device)


def check_play_memory(cfg: DictConfig, device) -> None:
    """``play.num_envs`` envs against the memory free where they run."""
    n = int(cfg.play.num_envs)
    memory({f"play.num_envs={n}": env_bytes(cfg, n)}, n, device)


def available_memory(device) -> tuple[int | None, str]:
    """(bytes free, where) for tensors on ``device``; (None, "") where it cannot be told."""
    import torch

    device = torch.device(device)
    if device.type == "cuda":
        free, _ = torch.cuda.mem_get_info(device)
        return int(free), f"free on {device}"
    available = _meminfo_available()
    limit = _cgroup_room()
    if limit is not None and (available is None or limit < available):
        return limit, "left under this process's memory limit (cgroup)"
    return available, "available on this machine"


def _meminfo_available() -> int | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:  # not Linux: the physical memory, all of it
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def _cgroup_room() -> int | None:
    """Bytes left under the cgroup's memory limit (v2, then v1), or None without one."""
    for limit_file, usage_file in (
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
        ("/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes"),
    ):
        try:
            raw = pathlib.Path(limit_file).read_text().strip()
            if raw == "max" or int(raw) >= 2**60:  # no limit
                return None
            return max(0, int(raw) - int(pathlib.Path(usage_file).read_text().strip()))
        except (OSError, ValueError):
            continue
    return None


def _size(n: float) -> str:
    for unit, scale in (("PB", 1e15), ("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


# --- disk -------------------------------------------------------------------------------------

# Bytes per env in a checkpoint besides its observation history (the simulator's and task's
# state, the curricula's draws): ~1 kB, from checkpoints of 4 and 256 envs.
CHECKPOINT_ENV_BYTES = 1000
# Room for what a run writes besides checkpoints before its first one: configs, log lines,
# metrics rows, curriculum snapshots, TensorBoard events.
LOG_BYTES = 1 << 20


def checkpoint_bytes(cfg: DictConfig, num_envs: int) -> int:
    """The size of one checkpoint: the networks with Adam's moments (12 bytes a parameter), the
    gate's segment log and each env's state with its observation history."""
    obs = OBS_DIM * int(cfg.env.history)
    params = parameter_count(cfg, obs, len(PRIVILEGED_KEYS), NUM_ACTIONS)
    segments = 4 * 16 * (int(cfg.gate.log_segments) + 1)
    return 12 * params + segments + int(num_envs) * (CHECKPOINT_ENV_BYTES + 4 * obs)


def disk_space(cfg: DictConfig, folder: str | os.PathLike, label: str) -> None:
    """The disk under ``folder`` holds the run's first checkpoint twice (checkpoints/iter_….pt and
    latest.pt, each written whole before it replaces the last), or a one-line ConfigError."""
    import shutil

    probe = pathlib.Path(folder).expanduser().absolute()
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    try:
        free = shutil.disk_usage(probe).free
    except OSError:
        return  # cannot be told: the writes themselves will say
    one = checkpoint_bytes(cfg, int(cfg.env.num_envs))
    if free < 2 * one + LOG_BYTES:
        raise ConfigError(
            f"{label}: {_size(free)} free on its disk, and a checkpoint of this run is about "
            f"{_size(one)} (the first is written twice: checkpoints/iter_….pt and latest.pt); "
            "free some space or write elsewhere (run_root=…)"
        )


def environment(cfg: DictConfig, *, logger: bool = True) -> None:
    """What the composed config needs from this machine: devices, simulator, robot model and (for
    training, ``logger``) the logger's package."""
    _devices(cfg)
    _robot(cfg)
    if logger and "logger" in cfg:
        require_backend(cfg.logger)


def _devices(cfg: DictConfig) -> None:
    import torch

    device = str(cfg.get("device", "auto"))
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"device={device}: CUDA is not available on this machine (device=auto or cpu)")
    if cfg.sim.name != "warp":
        return
    try:
        import ahc.envs.sim.warp_gpu  # noqa: F401  (optional: only sim=warp imports MuJoCo Warp)
    except ImportError as exc:
        raise ConfigError(f"sim=warp needs MuJoCo Warp ({brief(exc)}); sim=mujoco runs on the CPU") from None
    resolve_device(cfg.device, cfg.sim)


def _robot(cfg: DictConfig) -> None:
    if cfg.robot.model.source == "menagerie":
        # Here: mujoco is needed for a Menagerie model only (`ahc show` and `ahc report` import this module).
        from ahc.envs.robots.builder import menagerie_model

        menagerie_model(cfg.robot)
