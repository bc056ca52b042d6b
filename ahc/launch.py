"""Starting and ending the ranks of a data-parallel run (``torch.distributed``), one per GPU:
under ``torchrun``, or started by ``ahc train distributed=true`` itself (:func:`start_ranks`);
NCCL for CUDA tensors, gloo for the rest (README, "Multi-GPU and sweeps"; docs/design.md §6)."""

from __future__ import annotations

import atexit
import logging
import os
import pathlib
import sys
from collections.abc import Sequence

from omegaconf import DictConfig

from ahc import distributed
from ahc.config import boolean, get, register_validator
from ahc.distributed import ENV_LOCAL_RANK
from ahc.errors import AhcError, ConfigError
from ahc.placement import envs_per_rank
from ahc.rundir import HELD_FOR_RANKS

log = logging.getLogger("ahc.launch")

# The environment torchrun (and `ahc train distributed=true`) gives each rank.
ENV_RANK, ENV_WORLD = "RANK", "WORLD_SIZE"


class RanksFailed(AhcError):
    """The ranks started by :func:`spawn` exited with a non-zero code (they printed why)."""

    def __init__(self, message: str, exit_code: int):
        super().__init__(message)
        self.exit_code = exit_code


# --- how many ranks ------------------------------------------------------------------------------


def launched() -> bool:
    """Was this process started as a rank (torchrun's WORLD_SIZE is set)?"""
    return ENV_WORLD in os.environ


def env_world_size() -> int:
    return int(os.environ.get(ENV_WORLD, "1"))


def nproc_setting(cfg: DictConfig) -> int | None:
    """``nproc_per_node`` as an int, or None for ``auto``."""
    v = get(cfg, "nproc_per_node")
    if v == "auto":
        return None
    if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
        raise ConfigError(f"nproc_per_node={v!r}: must be auto or a positive integer")
    return v


def _visible_gpus() -> int:
    """What ``nproc_per_node=auto`` starts: the CUDA devices this process sees
    (``CUDA_VISIBLE_DEVICES``: a Slurm allocation, a pinned job)."""
    import torch

    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    if count == 0:
        raise ConfigError(
            "distributed=true with nproc_per_node=auto counts CUDA devices and sees none; "
            "set nproc_per_node=N to run N CPU processes (gloo)"
        )
    return count


def planned_ranks(cfg: DictConfig, *, count_gpus: bool = False) -> int:
    """The number of ranks a run of ``cfg`` trains on, once env.num_envs is checked to split over
    them: torchrun's WORLD_SIZE, ``nproc_per_node`` with ``distributed=true`` (``auto``: the
    visible CUDA devices, counted only with ``count_gpus``: unknown, 1, when composing a job that
    runs elsewhere), else 1. Validates ``distributed`` and ``nproc_per_node`` too."""
    on = boolean(cfg, "distributed")
    nproc = nproc_setting(cfg)
    if launched():
        world = env_world_size()
    elif on:
        world = nproc if nproc is not None else (_visible_gpus() if count_gpus else 1)
    else:
        world = 1
    num_envs = get(cfg, "env.num_envs") if "env" in cfg else None
    if isinstance(num_envs, int) and not isinstance(num_envs, bool) and num_envs > 0:
        envs_per_rank(num_envs, world)
    return world


@register_validator
def validate_distributed_config(cfg: DictConfig) -> None:
    """``distributed`` (bool), ``nproc_per_node`` (auto | int >= 1), and env.num_envs divisible
    by the ranks when their number is known (:func:`planned_ranks`)."""
    if "distributed" in cfg:  # absent: a config composed without conf/config.yaml's top level
        planned_ranks(cfg)


# --- the process group ---------------------------------------------------------------------------


def init() -> bool:
    """Join the process group of a torchrun launch (idempotent). False in a plain process.

    One group for every collective: ``cpu:gloo,cuda:nccl`` when CUDA is present (CUDA tensors go
    through NCCL, the few CPU ones and pickled objects through gloo), ``gloo`` otherwise. Rank r's
    current CUDA device is ``LOCAL_RANK`` (when it has that many devices).
    """
    if distributed.initialized():
        return True
    if not launched():
        return False
    import torch
    import torch.distributed as dist

    backend = "gloo"
    if torch.cuda.is_available():
        local = int(os.environ.get(ENV_LOCAL_RANK, "0"))
        if local < torch.cuda.device_count():
            torch.cuda.set_device(local)
        backend = "cpu:gloo,cuda:nccl"
    dist.init_process_group(backend=backend)
    atexit.register(destroy)
    return True


def destroy() -> None:
    if distributed.initialized():
        import torch.distributed as dist

        dist.destroy_process_group()


def finish() -> None:
    """End the process group of a run every rank has finished (or stopped on the same iteration):
    a barrier, then the destroy, so that no rank closes its gloo pairs while a peer may still be in
    its last collective (a rank of a finished run aborted at exit in CI, "terminate called without
    an active exception"; the cause was not isolated). The ``atexit`` destroy stays for the
    failure paths, where a barrier would wait for a rank that is gone."""
    if distributed.active():
        import torch.distributed as dist

        dist.barrier()
    destroy()


def exit_rank() -> None:
    """Leave a rank whose run has finished (every file closed, the group destroyed) at once:
    flush the logs and streams, then ``os._exit(0)``. The C++ side of gloo and torch tears down
    in static destructors after Python's exit, and there a rank has aborted ("terminate called
    without an active exception", exit -6, the run complete), which torchrun reports as a failed
    run. A rank has nothing left to do then, so it skips that teardown."""
    destroy()
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):  # os._exit drops what sits in their buffers
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed or broken pipe: nothing to flush into
            pass
    os._exit(0)


# --- starting the ranks --------------------------------------------------------------------------


def spawns(cfg: DictConfig) -> bool:
    """Does a job of ``cfg`` start ranks rather than train (``distributed=true`` outside torchrun)?"""
    return bool(cfg.get("distributed", False)) and not launched()


def check_spawn(cfg: DictConfig) -> int:
    """The number of ranks a job of ``cfg`` would start; ConfigError when they cannot be started
    (a Slurm step of several tasks, no GPU to count, env.num_envs not divisible by them)."""
    if int(os.environ.get("SLURM_NTASKS", "1")) > 1 and "SLURM_STEP_ID" in os.environ:
        raise ConfigError(
            "distributed=true in a Slurm step of several tasks: run one task per node "
            "(hydra.launcher.tasks_per_node=1) with its GPUs; ahc starts one rank per GPU"
        )
    return planned_ranks(cfg, count_gpus=True)


def start_ranks(cfg: DictConfig, out: pathlib.Path, *, resume: bool, overrides: Sequence[str]) -> None:
    """Train the job of ``cfg`` as ranks started on this node that write into ``out``: they
    re-compose the job's ``overrides`` (or, resuming, the run's saved ones); rank 0 rewrites
    ``.hydra/`` with the same content."""
    nproc = check_spawn(cfg)
    folder = quote(str(out.resolve()))
    # The ranks recompose a resumed run from its .hydra/overrides.yaml (this job just wrote it).
    args = [f"resume={folder}"] if resume else list(overrides)
    # This job holds the folder's lock; rank 0 writes into it under that lock (no second one).
    before = os.environ.get(HELD_FOR_RANKS)
    os.environ[HELD_FOR_RANKS] = str(out.resolve())
    try:
        spawn([*args, f"hydra.run.dir={folder}"], nproc)
    finally:
        if before is None:
            os.environ.pop(HELD_FOR_RANKS, None)
        else:
            os.environ[HELD_FOR_RANKS] = before


def spawn(train_args: Sequence[str], nproc: int) -> None:
    """Run ``ahc train TRAIN_ARGS`` as ``nproc`` ranks on this node (torch.distributed.run,
    standalone rendezvous on a free local port) and wait; raise :class:`RanksFailed` if any rank
    failed (each has printed its own error line)."""
    from torch.distributed.elastic.multiprocessing.api import SignalException
    from torch.distributed.elastic.multiprocessing.errors import ChildFailedError
    from torch.distributed.run import get_args_parser
    from torch.distributed.run import run as torchrun

    argv = ["--standalone", f"--nproc_per_node={nproc}", "--module", "ahc.cli", "train", *train_args]
    args = get_args_parser().parse_args(argv)
    log.info(
        "starting %d ranks: torchrun --standalone --nproc_per_node=%d -m ahc.cli train %s",
        nproc,
        nproc,
        " ".join(train_args),
    )
    try:
        torchrun(args)
    except ChildFailedError as exc:
        codes = sorted({f.exitcode for f in exc.failures.values()}, key=lambda c: (c < 0, -abs(c)))
        code = next((c for c in codes if c > 0), 1)
        raise RanksFailed(f"distributed training failed: rank exit codes {codes}", code) from None
    except SignalException as exc:
        # Ctrl-C (or SIGTERM): the launcher has passed it on to the ranks, which checkpointed on
        # an iteration boundary and exited; stop like a one-process run.
        log.warning("%s: ranks stopped", exc)
        raise KeyboardInterrupt from None
    sys.stdout.flush()


def quote(value: str) -> str:
    """``value`` as a Hydra override value, quoted when it holds characters Hydra would parse."""
    import re

    if re.fullmatch(r"[\w./:@+-]+", value):
        return value
    for q in ("'", '"'):
        if q not in value:
            return f"{q}{value}{q}"
    raise ConfigError(f"{value}: a path with both quote characters cannot be passed to the ranks")
