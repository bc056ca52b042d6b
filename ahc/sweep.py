"""One GPU (or a few, or a share of one) per local sweep job, ``hydra/launcher=joblib_gpu``: each
joblib worker claims a slot of GPUs at its first job, since its CUDA context cannot move, and
jobs sharing a GPU run under CUDA MPS (README, "Multi-GPU and sweeps")."""

from __future__ import annotations

import logging
import math
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from ahc.errors import ConfigError

log = logging.getLogger("ahc.sweep")

CUDA_VISIBLE_DEVICES = "CUDA_VISIBLE_DEVICES"
RESOLVER = "ahc_gpu_slots"
MPS_CONTROL = "nvidia-cuda-mps-control"
# What sharing costs without MPS, as measured (docs/benchmarks.md, "Jobs sharing a GPU").
UNSHARED_PRICE = (
    "together they step about as many envs a second as one job alone, and more with MPS "
    '(docs/benchmarks.md, "jobs sharing a GPU")'
)

# This process's claim: (lock folder, slot, open file descriptor holding the lock).
_claim: tuple[str, int, int] | None = None


def visible_gpus() -> list[str]:
    """The GPUs this process may use: ``CUDA_VISIBLE_DEVICES`` when set, else every CUDA device."""
    env = os.environ.get(CUDA_VISIBLE_DEVICES)
    if env is not None:
        return [g.strip() for g in env.split(",") if g.strip() and g.strip() != "-1"]
    try:
        import torch

        return [str(i) for i in range(torch.cuda.device_count())] if torch.cuda.is_available() else []
    except Exception:
        return []


def _gpu_list(gpus: Any) -> list[str]:
    if gpus is None:
        return visible_gpus()
    if OmegaConf.is_config(gpus):
        gpus = OmegaConf.to_container(gpus)
    if isinstance(gpus, int | str):
        gpus = [gpus]
    return [str(g) for g in gpus]


def _per_job(gpus_per_job: Any) -> tuple[int, int]:
    """(GPUs per job, jobs per GPU) of ``gpus_per_job``: k >= 1 GPUs, or 1/m of one GPU."""
    try:
        k = float(gpus_per_job)
    except (TypeError, ValueError):
        k = math.nan
    if k >= 1 and k == int(k):
        return int(k), 1
    m = round(1 / k) if 0 < k < 1 else 0
    if m < 2 or abs(1 / k - m) > 0.02 * m:
        raise ConfigError(
            f"hydra.callbacks.pin_gpus.gpus_per_job={gpus_per_job}: a whole number of GPUs (1, 2, "
            "...) or a share of one GPU, 1/m (0.5, 0.33, 0.25: m jobs on each GPU)"
        )
    return 1, m


def _mps_mode(value: Any) -> str:
    mode = str(value).lower()
    if mode not in ("auto", "false"):
        raise ConfigError(f"hydra.callbacks.pin_gpus.mps={value}: auto or false")
    return mode


def slot_gpus(gpus: Sequence[str], gpus_per_job: Any) -> list[list[str]]:
    """The GPU groups of the slots (a ConfigError when there is not even one).

    With a share of a GPU (``gpus_per_job`` = 1/m) each GPU is m slots, ordered so that the
    first jobs go to different GPUs.
    """
    k, m = _per_job(gpus_per_job)
    slots = [list(gpus[i * k : (i + 1) * k]) for _ in range(m) for i in range(len(gpus) // k)]
    if not slots:
        raise ConfigError(
            f"hydra/launcher=joblib_gpu: {len(gpus)} GPU(s) visible, {k} per job: no job can run "
            "(set hydra.callbacks.pin_gpus.gpus=[0,1,...] or run on a machine with CUDA devices)"
        )
    return slots


def gpu_slots(gpus: Any = None, gpus_per_job: Any = 1, mps: Any = "auto") -> int:
    """How many jobs can run at once (the OmegaConf resolver behind joblib_gpu's ``n_jobs``). It
    checks ``mps`` too: Hydra turns a callback's exception into a warning, a resolver's is an error."""
    _mps_mode(mps)
    return len(slot_gpus(_gpu_list(gpus), gpus_per_job))


if not OmegaConf.has_resolver(RESOLVER):
    OmegaConf.register_new_resolver(RESOLVER, gpu_slots)


def claim_slot(lock_dir: str, n_slots: int) -> int:
    """The slot this process holds in ``lock_dir`` (claimed on the first call, then kept)."""
    global _claim
    import fcntl

    if _claim is not None:
        if _claim[0] == lock_dir:
            return _claim[1]
        os.close(_claim[2])  # a worker reused by another sweep: give the old slot back
        _claim = None
    os.makedirs(lock_dir, exist_ok=True)
    for i in range(n_slots):
        fd = os.open(os.path.join(lock_dir, f"slot{i}.lock"), os.O_CREAT | os.O_RDWR, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        _claim = (lock_dir, i, fd)
        return i
    raise RuntimeError(
        f"more concurrent jobs than the {n_slots} GPU slot(s): set hydra.launcher.n_jobs <= {n_slots}"
    )


def pin(lock_dir: str, slots: Sequence[Sequence[str]]) -> str:
    """Claim a slot for this process and set ``CUDA_VISIBLE_DEVICES`` to its GPUs; returns them."""
    slot = claim_slot(lock_dir, len(slots))
    value = ",".join(slots[slot])
    os.environ[CUDA_VISIBLE_DEVICES] = value
    try:
        import torch

        if torch.cuda.is_initialized():
            log.warning("CUDA was initialised in this process before pinning: %s=%s may not apply",
                        CUDA_VISIBLE_DEVICES, value)  # fmt: skip
    except ImportError:
        pass
    return value


def _warn_unshared(why: str) -> None:
    log.warning("jobs share GPUs without CUDA MPS (%s): they time-slice them; %s", why, UNSHARED_PRICE)


class MpsDaemon:
    """The CUDA MPS control daemon for a sweep whose jobs share GPUs: started here unless one runs,
    and stopped at the end only if this sweep started it."""

    def __init__(self):
        self.started = False

    @staticmethod
    def _control(args: list[str], command: str | None = None) -> subprocess.CompletedProcess:
        # The daemon sees every GPU, so the ids the slots set in CUDA_VISIBLE_DEVICES keep their meaning.
        env = {k: v for k, v in os.environ.items() if k != CUDA_VISIBLE_DEVICES}
        try:
            return subprocess.run([MPS_CONTROL, *args], input=command and command + "\n", capture_output=True,
                                  text=True, env=env, timeout=30)  # fmt: skip
        except (OSError, subprocess.TimeoutExpired) as exc:
            return subprocess.CompletedProcess([MPS_CONTROL, *args], 1, "", str(exc))

    def start(self) -> None:
        """Start it, or use the one running; if neither can be, warn of what sharing costs."""
        started = self._control(["-d"]) if shutil.which(MPS_CONTROL) else None
        if started is None:
            _warn_unshared(f"{MPS_CONTROL} is not on PATH")
        elif started.returncode == 0:
            self.started = True
            log.info("CUDA MPS control daemon started for this sweep's shared GPUs (stopped at its end; "
                     "after an interrupted sweep: echo quit | %s)", MPS_CONTROL)  # fmt: skip
        elif self._control([], "get_server_list").returncode == 0:
            log.info("CUDA MPS: using the control daemon already running")
        else:
            _warn_unshared((started.stderr or started.stdout).strip() or f"{MPS_CONTROL} -d failed")

    def stop(self) -> None:
        if self.started:
            self._control([], "quit")
            self.started = False
            log.info("CUDA MPS control daemon stopped")


class PinGpus(Callback):
    """Hydra callback of ``hydra/launcher=joblib_gpu``: pins each sweep job's worker to its GPUs.

    joblib runs a sweep's jobs in a pool of worker processes, each job after another in the same
    worker, and a CUDA context, once a job made one, stays on its GPU for the worker's life. So
    the first job a worker runs claims a free slot (an exclusive ``flock`` on ``slot<i>.lock`` in
    a folder of this sweep, held until the worker exits, so a worker that dies frees its slot)
    and sets ``CUDA_VISIBLE_DEVICES`` to the slot's GPUs before anything touches CUDA; its later
    jobs keep it. Slot i holds ``gpus[i*k:(i+1)*k]`` (k = ``gpus_per_job``); with ``n_jobs`` =
    the number of slots (the config's default) no two running jobs share a GPU. Where slots
    share GPUs the sweep starts the MPS control daemon unless one runs, and stops it at the end
    if it started it.

    ``gpus``: the GPU ids to hand out (null: ``CUDA_VISIBLE_DEVICES`` of the launching process,
    else all CUDA devices); ``gpus_per_job``: GPUs per job (k > 1 wants ``distributed=true``),
    or 1/m to run m jobs on each GPU; ``mps``: where jobs share a GPU, start CUDA MPS (auto: if it
    can, else a warning; false: never).
    Only multiruns are pinned (a single run uses what it is given).
    """

    def __init__(self, gpus: Any = None, gpus_per_job: float = 1, mps: Any = "auto"):
        self.gpus = gpus if gpus is None else _gpu_list(gpus)
        self.gpus_per_job = gpus_per_job
        self.mps = mps  # checked by gpu_slots, where a ConfigError is an error line, not a warning
        self.lock_dir: str | None = None
        self.slots: list[list[str]] | None = None
        self.daemon: MpsDaemon | None = None

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        # In the launching process, before the jobs (and this object) go to the workers.
        self.slots = slot_gpus(_gpu_list(self.gpus), self.gpus_per_job)
        mps = _mps_mode(self.mps)
        if _per_job(self.gpus_per_job)[1] > 1:
            if mps == "false":
                _warn_unshared("pin_gpus.mps=false")
            else:
                self.daemon = MpsDaemon()
                self.daemon.start()
        self.lock_dir = tempfile.mkdtemp(prefix="ahc-gpu-slots-")
        log.info("GPU slots of this sweep: %s", "; ".join(",".join(s) for s in self.slots))

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        if self.lock_dir is None or self.slots is None:
            return
        value = pin(self.lock_dir, self.slots)
        log.info(
            "job %s: %s=%s (worker pid %d)",
            config.hydra.job.get("num"),
            CUDA_VISIBLE_DEVICES,
            value,
            os.getpid(),
        )

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        if self.lock_dir is not None:
            shutil.rmtree(self.lock_dir, ignore_errors=True)
        if self.daemon is not None:
            self.daemon.stop()
