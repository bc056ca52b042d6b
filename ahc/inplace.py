"""In-place updates of persistent state tensors, shared by the curricula, the task and the
simulators: a captured CUDA graph (:mod:`ahc.rl.rollout`) reads and writes them by address, so
they are overwritten, never reassigned."""

from __future__ import annotations

from collections.abc import Mapping

import torch


def masked_copy_(dst: torch.Tensor, mask: torch.Tensor, src: torch.Tensor) -> None:
    """``dst[mask] = src[mask]`` over the leading (env) dimension, in place and without boolean
    indexing (which would synchronise on CUDA)."""
    dst.copy_(torch.where(mask.view(-1, *([1] * (dst.dim() - 1))), src, dst))


def _check_shape(dst: torch.Tensor, src: torch.Tensor, what: str) -> None:
    # copy_ alone would broadcast a wrong-shaped saved tensor.
    if tuple(src.shape) != tuple(dst.shape):
        raise ValueError(f"{what} has shape {tuple(src.shape)}, expected {tuple(dst.shape)}")


def load_into(dst: torch.Tensor, src: torch.Tensor, what: str) -> None:
    """``dst.copy_(src)`` from a saved state, after checking the shapes agree; ``what`` names the
    tensor in the error."""
    _check_shape(dst, src, what)
    dst.copy_(src)


def load_tree(dst: Mapping, src: Mapping, what: str, *, partial: bool = False, prefix: str = "") -> None:
    """:func:`load_into` for every tensor of the nested mapping ``dst`` (dicts or TensorDicts)
    from the same keys of ``src``. Every shape is checked before anything is written, so a
    refused state leaves ``dst`` as it was. ``partial``: a key ``src`` lacks (a checkpoint from
    before it existed) keeps its value; ``prefix`` starts the names in errors."""
    pairs = []

    def walk(d: Mapping, s: Mapping, path: str) -> None:
        for key, value in d.items():
            if key not in s and partial:
                continue
            if isinstance(value, torch.Tensor):
                pairs.append((value, s[key], path + key))
            else:
                walk(value, s[key], f"{path}{key}.")

    walk(dst, src, prefix)
    for tensor, saved, name in pairs:
        _check_shape(tensor, saved, f"{what} {name!r}")
    for tensor, saved, _ in pairs:
        tensor.copy_(saved)
