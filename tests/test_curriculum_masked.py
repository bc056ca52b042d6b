"""Masked sampling: drawing for every env but using a few counts only the used draws."""

import math

import torch

from ahc.config import compose
from ahc.curriculum.factory import build_curricula


def test_masked_sample_counts_only_used_draws():
    cfg = compose()
    a, _, _ = build_curricula(cfg, num_envs=64, device="cpu")
    b, _, _ = build_curricula(cfg, num_envs=64, device="cpu")
    mask = torch.zeros(64, dtype=torch.bool)
    mask[::4] = True
    cell_a, cmd_a = a.sample(64, mask)
    cell_b, cmd_b = b.sample(64)
    assert torch.equal(cell_a, cell_b) and torch.equal(cmd_a, cmd_b), "the mask must not change the draws"
    a.update()
    b.update()
    sa, sb = a.snapshot(), b.snapshot()
    assert sa["vx_counts_iteration"].sum() == 16 and sb["vx_counts_iteration"].sum() == 64
    assert float(sa["max_vx"]) == float(cmd_a[mask, 0].max())
    none = build_curricula(cfg, num_envs=8, device="cpu")[0]
    none.sample(8, torch.zeros(8, dtype=torch.bool))
    assert none.summary()["max_vx"].item() == -math.inf
