"""Data-parallel training over several processes (``torch.distributed``), one rank per GPU.

How a run becomes distributed:

- under ``torchrun`` (``RANK``, ``WORLD_SIZE``, ``LOCAL_RANK`` in the environment), every
  process is one rank: ``torchrun --nproc_per_node=K -m ahc.cli train ...``;
- ``ahc train distributed=true`` outside torchrun: the Hydra job (in its run folder) starts
  ``python -m torch.distributed.run --standalone --nproc_per_node=K -m ahc.cli train <the job's
  overrides> hydra.run.dir=<that folder>`` and waits for it (:func:`spawn`). K is
  ``nproc_per_node`` (``auto``: the visible CUDA devices). This is also how a Slurm job (one task
  with K GPUs, ``hydra/launcher=slurm_gpu``) or a local sweep job pinned to K GPUs
  (``hydra/launcher=joblib_gpu``) trains on all of its GPUs.

The backend is NCCL for CUDA tensors and gloo for CPU ones (one process group with both when
CUDA is present, gloo alone otherwise); rank r trains on ``cuda:LOCAL_RANK``.

What each rank owns and what all ranks share (the trainer, :mod:`ahc.training`):

- per rank: ``env.num_envs / WORLD_SIZE`` envs, the simulator, the task, the success gate's
  segment sums, and every random stream (simulator randomisation, commands, payloads, action
  noise, minibatch shuffles), seeded by :func:`rank_seed` (rank 0 keeps ``seed``: a one-process
  run is unchanged);
- shared, identical on every rank: the networks (rank 0's initialisation is broadcast), the
  optimiser (gradients averaged by one flattened all-reduce per minibatch,
  :func:`average_gradients`), the learning rate (adapted on the all-reduced KL), the
  observation normalisers (batch moments combined over ranks, :func:`combine_moments`), and
  the curricula: before each ``velocity.update()`` the curriculum reduces this iteration's
  counts over ranks in place (``velocity.reduce_()``), so every rank computes the same ratings,
  active set, sampling distribution and summary, and the payload curriculum, which steps from
  that summary, the same stage.

A finished run ends every rank together (:func:`finish`: a barrier, then the group destroyed), and
a rank leaves without the C++ libraries' exit-time teardown (:func:`exit_rank`).

Every helper here is a no-op (or the one-process computation) when no process group with more
than one rank is running.
"""

from __future__ import annotations

import atexit
import logging
import os
import sys
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

from omegaconf import DictConfig

from ahc.config import boolean, get, register_validator
from ahc.errors import AhcError, ConfigError

if TYPE_CHECKING:
    import torch
    from torch import Tensor

log = logging.getLogger("ahc.distributed")

# The environment torchrun (and `ahc train distributed=true`) gives each rank.
ENV_RANK, ENV_WORLD, ENV_LOCAL_RANK = "RANK", "WORLD_SIZE", "LOCAL_RANK"
# Random streams of ranks > 0 (ahc.curriculum.factory.stream_seed): far from the curricula's
# streams 0 and 1, and mixed with the seed, so seed=1 rank 0 and seed=0 rank 1 do not collide.
RANK_STREAM_BASE = 1000


class RanksFailed(AhcError):
    """The ranks started by :func:`spawn` exited with a non-zero code (they printed why)."""

    def __init__(self, message: str, exit_code: int):
        super().__init__(message)
        self.exit_code = exit_code


# --- config ------------------------------------------------------------------------------------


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


def check_divisible(num_envs: int, world: int) -> None:
    if world > 1 and num_envs % world:
        raise ConfigError(
            f"env.num_envs={num_envs}: not divisible by the {world} ranks "
            "(env.num_envs is the total over all ranks; each trains num_envs / ranks envs)"
        )


@register_validator
def validate_distributed_config(cfg: DictConfig) -> None:
    """``distributed`` (bool), ``nproc_per_node`` (auto | int >= 1), and env.num_envs divisible
    by the ranks when their number is known (torchrun's WORLD_SIZE, or an explicit
    ``nproc_per_node`` with ``distributed=true``)."""
    if "distributed" not in cfg:  # a config composed without conf/config.yaml's top level
        return
    on = boolean(cfg, "distributed")
    nproc = nproc_setting(cfg)
    world = env_world_size() if launched() else (nproc if on and nproc else 1)
    num_envs = get(cfg, "env.num_envs") if "env" in cfg else None
    if isinstance(num_envs, int) and not isinstance(num_envs, bool) and num_envs > 0:
        check_divisible(num_envs, world)


def resolve_nproc(cfg: DictConfig) -> int:
    """The number of ranks ``distributed=true`` starts: ``nproc_per_node``, or with ``auto`` the
    CUDA devices this process sees (``CUDA_VISIBLE_DEVICES``: a Slurm allocation, a pinned job)."""
    n = nproc_setting(cfg)
    if n is not None:
        return n
    import torch

    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    if count == 0:
        raise ConfigError(
            "distributed=true with nproc_per_node=auto counts CUDA devices and sees none; "
            "set nproc_per_node=N to run N CPU processes (gloo)"
        )
    return count


# --- the process group ---------------------------------------------------------------------------


def _dist():
    import torch.distributed as dist

    return dist


def initialized() -> bool:
    dist = _dist()
    return dist.is_available() and dist.is_initialized()


def init() -> bool:
    """Join the process group of a torchrun launch (idempotent). False in a plain process.

    One group for every collective: ``cpu:gloo,cuda:nccl`` when CUDA is present (CUDA tensors go
    through NCCL, the few CPU ones and pickled objects through gloo), ``gloo`` otherwise. Rank r's
    current CUDA device is ``LOCAL_RANK`` (when it has that many devices).
    """
    if initialized():
        return True
    if not launched():
        return False
    import torch

    dist = _dist()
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
    if initialized():
        _dist().destroy_process_group()


def finish() -> None:
    """End the process group of a run every rank has finished (or stopped on the same iteration):
    a barrier, then the destroy, so that no rank closes its gloo pairs while a peer may still be in
    its last collective (a rank of a finished run aborted at exit in CI, "terminate called without
    an active exception"; the cause was not isolated). The ``atexit`` destroy stays for the
    failure paths, where a barrier would wait for a rank that is gone."""
    if active():
        _dist().barrier()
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


def world_size() -> int:
    return _dist().get_world_size() if initialized() else 1


def rank() -> int:
    return _dist().get_rank() if initialized() else 0


def local_rank() -> int:
    return int(os.environ.get(ENV_LOCAL_RANK, "0")) if initialized() else 0


def is_main() -> bool:
    """Rank 0 (or a plain process): the one that writes the run folder."""
    return rank() == 0


def active() -> bool:
    """A process group of more than one rank is running (collectives do something)."""
    return initialized() and world_size() > 1


def rank_seed(seed: int, rank_: int) -> int:
    """The seed of rank ``rank_``'s random streams: ``seed`` itself on rank 0."""
    if rank_ == 0:
        return int(seed)
    from ahc.curriculum.factory import stream_seed

    return stream_seed(int(seed), RANK_STREAM_BASE + int(rank_))


def local_num_envs(num_envs: int) -> int:
    """This rank's share of the global ``env.num_envs`` (ConfigError if it does not divide)."""
    w = world_size()
    check_divisible(num_envs, w)
    return num_envs // w


# --- collectives ---------------------------------------------------------------------------------


def all_reduce_sum_(t: Tensor) -> Tensor:
    """Sum ``t`` over ranks in place (no-op in a single process); returns ``t``."""
    if active():
        _dist().all_reduce(t, op=_dist().ReduceOp.SUM)
    return t


def all_reduce_max_(t: Tensor) -> Tensor:
    if active():
        _dist().all_reduce(t, op=_dist().ReduceOp.MAX)
    return t


def sum_in_place_(tensors: Sequence[Tensor]) -> None:
    """Sum same-dtype, same-device tensors over ranks with one all-reduce, each updated in place."""
    if not active() or not tensors:
        return
    import torch

    flat = all_reduce_sum_(torch.cat([t.reshape(-1) for t in tensors]))
    _unflatten_into(flat, tensors)


def _unflatten_into(flat: Tensor, tensors: Sequence[Tensor]) -> int:
    """Copy consecutive slices of ``flat`` back into ``tensors``; returns the elements used."""
    offset = 0
    for t in tensors:
        n = t.numel()
        t.copy_(flat[offset : offset + n].view_as(t))
        offset += n
    return offset


def average_gradients(params: Iterable[torch.nn.Parameter], *extra: Tensor) -> list[Tensor]:
    """Average the gradients of ``params`` over ranks with one flattened all-reduce, in place.

    ``extra`` 0-dim tensors (e.g. the minibatch KL) ride along in the same all-reduce and come
    back averaged. A parameter without a gradient is skipped (every rank has the same graph, so
    the same ones). In a single process: nothing happens and ``extra`` is returned as given.
    """
    if not active():
        return list(extra)
    import torch

    grads = [p.grad for p in params if p.grad is not None]
    dtype = grads[0].dtype if grads else extra[0].dtype
    flat = torch.cat([g.reshape(-1) for g in grads] + [e.detach().reshape(1).to(dtype) for e in extra])
    all_reduce_sum_(flat)
    flat /= world_size()
    offset = _unflatten_into(flat, grads)
    return [flat[offset + i].to(e.dtype) for i, e in enumerate(extra)]


def broadcast_module_(module: torch.nn.Module, src: int = 0) -> None:
    """Make every parameter and buffer of ``module`` rank ``src``'s (at start: one initialisation)."""
    if not active():
        return
    import torch

    with torch.no_grad():
        for t in [*module.parameters(), *module.buffers()]:
            _dist().broadcast(t.data, src=src)


def mean_std(x: Tensor) -> tuple[Tensor, Tensor]:
    """Mean and (Bessel-corrected) std of ``x`` over every rank's elements: ``x.mean(), x.std()``
    in a single process (float64 sums over ranks otherwise)."""
    if not active():
        return x.mean(), x.std()
    import torch

    xd = x.detach().double()
    s = torch.stack(
        [xd.sum(), xd.square().sum(), torch.tensor(float(x.numel()), dtype=torch.float64, device=x.device)]
    )
    all_reduce_sum_(s)
    total, sq, n = s[0], s[1], s[2]
    mean = total / n
    var = ((sq - n * mean.square()) / (n - 1).clamp(min=1)).clamp(min=0)
    return mean.to(x.dtype), var.sqrt().to(x.dtype)


def combine_moments(n: int | Tensor, mean: Tensor, m2: Tensor) -> tuple[Tensor | int, Tensor, Tensor]:
    """Pool per-rank batch moments (count, mean, M2 = Σ (x - mean)²) into the moments of the union
    of all ranks' batches; every rank gets the same (all-reduced) result. Two all-reduces: the
    counts and weighted means, then M2 around the pooled mean (no catastrophic cancellation)."""
    if not active():
        return n, mean, m2
    import torch

    dev = mean.device
    n_t = torch.as_tensor(n, dtype=torch.float64, device=dev).reshape(1)
    first = torch.cat([n_t, mean.double() * n_t])
    all_reduce_sum_(first)
    total = first[0]
    pooled = first[1:] / total.clamp(min=1)
    second = m2.double() + n_t * (mean.double() - pooled).square()
    all_reduce_sum_(second)
    return total, pooled, second


def any_rank(flag: bool) -> bool:
    """True on every rank when ``flag`` is true on any (e.g. a Ctrl-C seen by one rank)."""
    if not active():
        return bool(flag)
    import torch

    t = torch.tensor([1.0 if flag else 0.0])
    all_reduce_max_(t)
    return bool(t.item() > 0)


def check_same(values: Tensor, what: str) -> None:
    """Raise if ``values`` (a float64 vector) differs between ranks (bit for bit)."""
    if not active():
        return
    import torch

    v = torch.nan_to_num(values.detach().double().reshape(-1), nan=1e300)
    hi, lo = v.clone(), -v
    all_reduce_max_(hi)
    all_reduce_max_(lo)
    if not torch.equal(hi, -lo):
        raise RuntimeError(f"ranks disagree on {what}: the data-parallel state diverged")


def gather_to_main(obj: Any) -> list[Any] | None:
    """Rank 0 gets ``[obj of rank 0, obj of rank 1, ...]``; the other ranks get None."""
    if not active():
        return [obj]
    dist = _dist()
    out = [None] * world_size() if is_main() else None
    dist.gather_object(obj, out, dst=0)
    return out


def broadcast_object(obj: Any, src: int = 0) -> Any:
    """Rank ``src``'s ``obj`` on every rank (pickled)."""
    if not active():
        return obj
    box = [obj]
    _dist().broadcast_object_list(box, src=src)
    return box[0]


def to_cpu(obj: Any) -> Any:
    """A copy of nested dicts/lists/tuples with every tensor on the CPU (for gathering)."""
    import torch

    if isinstance(obj, torch.Tensor):
        return obj.detach().cpu()
    if isinstance(obj, dict):
        return {k: to_cpu(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return type(obj)(to_cpu(v) for v in obj)
    return obj


# --- starting the ranks --------------------------------------------------------------------------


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
