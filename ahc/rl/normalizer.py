"""Running mean / std normaliser of network inputs (docs/design.md §8).

Statistics are merged batch by batch with the parallel variance formula of Chan, Golub &
LeVeque (1979) in float64 accumulators, so a long run (10^9 samples) neither loses precision
nor drifts. ``forward`` only reads float32 copies of the statistics: it never updates them
(updates are explicit, see :meth:`RunningNormalizer.update`) and has no data-dependent
branches, so it traces and exports (TorchScript / ONNX) as three element-wise ops.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import nn

from ahc import distributed


class RunningNormalizer(nn.Module):
    """``y = clamp((x - mean) / (std + eps), -clip, clip)`` over the last dimension.

    Args:
        dim: size of the last dimension of the inputs.
        clip: bound on the normalised values.
        eps: added to the std (rsl_rl's ``EmpiricalNormalization`` uses 1e-2) so that a feature
            that is constant so far does not turn a later change into a huge input.
        enabled: ``False`` makes ``forward`` the identity and ``update`` a no-op (the buffers are
            kept, so state dicts have the same keys either way).
    """

    # The buffers registered in __init__, for the type checker only: TorchScript would try to
    # resolve class-level annotations as attribute types, and fails on these.
    if TYPE_CHECKING:
        count: torch.Tensor
        mean64: torch.Tensor
        m2: torch.Tensor
        mean: torch.Tensor
        std: torch.Tensor

    def __init__(self, dim: int, *, clip: float, eps: float, enabled: bool = True):
        super().__init__()
        self.dim, self.clip, self.eps, self.enabled = dim, float(clip), float(eps), bool(enabled)
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.register_buffer("mean64", torch.zeros(dim, dtype=torch.float64))
        # M2 = Σ (x - mean)^2 over all samples seen (Welford's second moment).
        self.register_buffer("m2", torch.zeros(dim, dtype=torch.float64))
        # float32 views used by forward; refreshed by update() and load_state_dict().
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    @property
    def var(self) -> torch.Tensor:
        """Population variance of everything seen (1 before the first sample)."""
        return torch.where(self.count > 0, self.m2 / self.count.clamp(min=1), torch.ones_like(self.m2))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Merge a batch ``x`` of shape (..., dim) into the statistics (no host synchronisation).

        Collective in data-parallel training (every rank calls it with its own batch): the batch
        moments are pooled over ranks first, so every rank's statistics stay identical.
        """
        moments = self._moments(x)
        if moments is not None:
            self._merge(*distributed.combine_moments(*moments))

    def _moments(self, x: torch.Tensor) -> tuple[int, torch.Tensor, torch.Tensor] | None:
        """(count, mean, M2) of a batch, float64; None when disabled or empty."""
        if not self.enabled:
            return None
        x = x.reshape(-1, self.dim)
        n_b = x.shape[0]
        if n_b == 0:
            return None
        # The batch moments in the input dtype: var_mean is a Welford reduction on CPU and CUDA,
        # accurate in float32 for one batch and free of a float64 copy of a large rollout.
        var_b, mean_b = torch.var_mean(x, dim=0, correction=0)
        return n_b, mean_b.double(), var_b.double() * n_b

    def _merge(self, n_b: int | torch.Tensor, mean_b: torch.Tensor, m2_b: torch.Tensor) -> None:
        """Merge batch moments into the statistics (Chan et al.), every buffer in place."""
        n_a = self.count
        n = n_a + n_b
        delta = mean_b - self.mean64
        self.mean64 += delta * (n_b / n)
        self.m2 += m2_b + delta.square() * (n_a * n_b / n)
        self.count.copy_(n)
        self._refresh()

    def _refresh(self) -> None:
        self.mean.copy_(self.mean64.to(self.mean.dtype))
        self.std.copy_(self.var.sqrt().to(self.std.dtype))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.enabled:
            return x
        return ((x - self.mean) / (self.std + self.eps)).clamp(-self.clip, self.clip)

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)
        # The float32 views are derived data: recompute them from the float64 accumulators so a
        # checkpoint edited or written by another version cannot make them disagree.
        with torch.no_grad():
            self._refresh()
