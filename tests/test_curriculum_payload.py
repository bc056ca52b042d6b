"""Payload curricula: Eq 10 stage advance, fixed and none."""

import math

import pytest
import torch

from ahc.config import compose
from ahc.curriculum.factory import build_payload_curriculum
from ahc.curriculum.payload import StagedPayload

STAGES = [([[0.0, 4.0]], [1.0]), ([[0.0, 4.0], [4.0, 8.0]], [0.5, 0.5]), ([[8.0, 9.0]], [1.0])]


def staged(window=4, win_rate=0.6, epsilon=0.01):
    return StagedPayload(STAGES, win_rate=win_rate, window=window, epsilon=epsilon, seed=0, device="cpu")


def feed(p, win, vmax):
    return p.step(
        {
            "mean_win_rate": torch.tensor(win, dtype=torch.float64),
            "max_vx": torch.tensor(vmax, dtype=torch.float64),
        }
    )


@pytest.mark.parametrize(
    ("win", "growth", "advances"),
    [(0.7, 0.0, True), (0.7, 0.05, False), (0.5, 0.0, False), (0.5, 0.05, False)],
)
def test_advance_needs_both_eq10_conditions(win, growth, advances):
    p = staged()
    # window = 4: the first 4 steps fill the window (5 v_max values needed), no verdict yet.
    results = [feed(p, win, 1.0 + growth * i) for i in range(5)]
    assert results[:4] == [False] * 4
    assert results[4] is advances
    assert p.stage == (2 if advances else 1)


def test_threshold_edges_are_strict():
    # Eq 10 is strict: win rate > c, growth < ε.
    p = staged(window=2, win_rate=0.6, epsilon=0.01)
    assert not any(feed(p, 0.6, 1.0) for _ in range(3))
    # Growth exactly ε per iteration (0.25: exact in binary floating point).
    p = staged(window=2, win_rate=0.6, epsilon=0.25)
    assert not any(feed(p, 0.9, 1.0 + 0.25 * i) for i in range(3))


def test_window_mean_skips_iterations_without_matchups_and_resets_on_advance():
    p = staged(window=3)
    assert [feed(p, w, 2.0) for w in (math.nan, 0.8, math.nan, 0.7)] == [False, False, False, True]
    assert p.stage == 2
    # The new stage needs its own full window.
    assert [feed(p, 0.9, 2.0) for _ in range(4)] == [False, False, False, True]
    assert p.stage == 3
    # The last stage never advances.
    assert not any(feed(p, 1.0, 2.0) for _ in range(10))
    assert p.stage == 3 and p.num_stages == 3


def test_all_nan_or_no_samples_never_advance():
    p = staged(window=2)
    assert not any(feed(p, math.nan, 1.0) for _ in range(5))
    p = staged(window=2)
    assert not any(feed(p, 0.9, -math.inf) for _ in range(5))


def test_stage_masses_follow_the_stage():
    p = staged(window=1)
    assert p.sample(1000).max().item() <= 4.0
    feed(p, 0.9, 1.0)
    feed(p, 0.9, 1.0)
    assert p.stage == 2
    m = p.sample(1000)
    assert m.max().item() > 4.0 and m.max().item() <= 8.0 and m.dtype == torch.float32


def test_fixed_and_none():
    fixed = build_payload_curriculum(compose(["payload=fixed", "payload.range=[2.0,3.0]"]), "cpu")
    m = fixed.sample(500)
    assert m.shape == (500,) and m.min() >= 2.0 and m.max() <= 3.0
    assert fixed.step({"mean_win_rate": torch.tensor(1.0), "max_vx": torch.tensor(0.0)}) is False
    none = build_payload_curriculum(compose(["payload=none"]), "cpu")
    assert torch.equal(none.sample(7), torch.zeros(7))
    assert none.stage == 1


def test_default_staged_config_is_table1():
    p = build_payload_curriculum(compose(), "cpu")
    assert p.num_stages == 3
    ranges, weights = p.ranges(3)
    assert ranges.tolist() == [[0.0, 4.0], [4.0, 8.0], [8.0, 12.0]]
    assert weights.tolist() == pytest.approx([1 / 6, 2 / 6, 3 / 6], abs=1e-9)
