"""The collectives of data-parallel training (``torch.distributed``): generic operations on
tensors, modules and Python objects. Each object that holds shared state calls them on its own
tensors (the ranks are started and ended by :mod:`ahc.launch`).

Every helper here is a no-op (or the one-process computation) when no process group with more
than one rank is running.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import torch
    from torch import Tensor

# torchrun's index of a rank on its node (its GPU); ahc.launch reads the rest of its environment.
ENV_LOCAL_RANK = "LOCAL_RANK"


# --- the process group ---------------------------------------------------------------------------


def _dist():
    import torch.distributed as dist

    return dist


def initialized() -> bool:
    dist = _dist()
    return dist.is_available() and dist.is_initialized()


def world_size() -> int:
    return _dist().get_world_size() if initialized() else 1


def rank() -> int:
    return _dist().get_rank() if initialized() else 0


def local_rank() -> int:
    """This rank's index on its node (its GPU), 0 outside a process group."""
    return int(os.environ.get(ENV_LOCAL_RANK, "0")) if initialized() else 0


def is_main() -> bool:
    """Rank 0 (or a plain process): the one that writes the run folder."""
    return rank() == 0


def active() -> bool:
    """A process group of more than one rank is running (collectives do something)."""
    return initialized() and world_size() > 1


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
