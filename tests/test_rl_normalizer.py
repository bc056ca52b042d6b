"""Running normaliser: streamed statistics against numpy, clipping, identity mode, state dicts."""

import numpy as np
import pytest
import torch

from ahc.rl.normalizer import RunningNormalizer


def _stream(gen, sizes, scale, offset):
    return [
        torch.randn(b, len(scale), generator=gen) * torch.tensor(scale) + torch.tensor(offset) for b in sizes
    ]


def test_streamed_batches_match_numpy_mean_and_var():
    gen = torch.Generator().manual_seed(0)
    # Batch sizes from 1 (no variance of its own) to thousands; features with a large offset
    # and very different spreads, where a naive Σx² formula in float32 would fail.
    batches = _stream(gen, [1, 7, 100, 1000, 5000, 3], [1.0, 0.01, 100.0], [1e3, 5.0, -1e4])
    norm = RunningNormalizer(3, clip=5.0, eps=1e-2)
    for b in batches:
        norm.update(b)
    ref = np.concatenate([b.double().numpy() for b in batches])
    assert norm.count.item() == len(ref)
    np.testing.assert_allclose(norm.mean64.numpy(), ref.mean(0), rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(norm.var.numpy(), ref.var(0), rtol=1e-5)
    np.testing.assert_allclose(norm.std.numpy(), ref.std(0), rtol=1e-5)
    assert norm.mean64.dtype == torch.float64 and norm.m2.dtype == torch.float64


def test_forward_normalises_and_clips():
    norm = RunningNormalizer(2, clip=3.0, eps=0.0)
    x = torch.tensor([[0.0, 10.0], [2.0, 30.0]])  # mean (1, 20), std (1, 10)
    norm.update(x)
    torch.testing.assert_close(norm(x), torch.tensor([[-1.0, -1.0], [1.0, 1.0]]))
    torch.testing.assert_close(norm(torch.tensor([[100.0, -1000.0]])), torch.tensor([[3.0, -3.0]]))


def test_eps_keeps_constant_features_finite():
    norm = RunningNormalizer(1, clip=5.0, eps=1e-2)
    norm.update(torch.full((50, 1), 4.0))
    assert norm(torch.tensor([[4.0]])).item() == 0.0
    assert norm(torch.tensor([[4.01]])).item() == pytest.approx(1.0, rel=1e-4)


def test_fresh_and_disabled_normalisers_are_identity():
    x = torch.randn(8, 3)
    torch.testing.assert_close(RunningNormalizer(3, clip=10.0, eps=0.0)(x), x)
    off = RunningNormalizer(3, clip=1.0, eps=1e-2, enabled=False)
    off.update(x * 100 + 7)
    assert off.count.item() == 0
    assert torch.equal(off(x * 50), x * 50)


def test_state_dict_round_trip_restores_statistics():
    gen = torch.Generator().manual_seed(1)
    a = RunningNormalizer(4, clip=5.0, eps=1e-2)
    for b in _stream(gen, [10, 20], [1.0, 2.0, 3.0, 4.0], [0.0, 1.0, 2.0, 3.0]):
        a.update(b)
    b = RunningNormalizer(4, clip=5.0, eps=1e-2)
    b.load_state_dict(a.state_dict())
    x = torch.randn(5, 4, generator=gen)
    assert torch.equal(a(x), b(x))
    # And both continue identically.
    more = torch.randn(30, 4, generator=gen)
    a.update(more), b.update(more)
    assert torch.equal(a.mean64, b.mean64) and torch.equal(a.m2, b.m2)
