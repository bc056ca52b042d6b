"""In-place updates of persistent state tensors, shared by the curricula, the task and the
simulators: a captured CUDA graph (:mod:`ahc.rl.rollout`) reads and writes them by address, so
they are overwritten, never reassigned."""

from __future__ import annotations

import torch


def masked_copy_(dst: torch.Tensor, mask: torch.Tensor, src: torch.Tensor) -> None:
    """``dst[mask] = src[mask]`` over the leading (env) dimension, in place and without boolean
    indexing (which would synchronise on CUDA)."""
    dst.copy_(torch.where(mask.view(-1, *([1] * (dst.dim() - 1))), src, dst))


def load_into(dst: torch.Tensor, src: torch.Tensor, what: str) -> None:
    """``dst.copy_(src)`` from a saved state, after checking the shapes agree (``copy_`` alone
    would broadcast a wrong-shaped one); ``what`` names the tensor in the error."""
    if tuple(src.shape) != tuple(dst.shape):
        raise ValueError(f"{what} has shape {tuple(src.shape)}, expected {tuple(dst.shape)}")
    dst.copy_(src)
