"""Sampled frequencies against the curricula's probabilities (seeded chi-square tests)."""

import pytest
import torch

from ahc.config import compose
from ahc.curriculum.elo import EloCurriculum
from ahc.curriculum.factory import build_grid, build_payload_curriculum
from ahc.curriculum.grid import GridCurriculum

# Reject at p < 1e-4: with fixed seeds the tests are deterministic, and a correct sampler
# passes with room to spare; the power checks below show that a wrong distribution fails.
ALPHA = 1e-4


def chi_square_p(counts: torch.Tensor, probs: torch.Tensor) -> float:
    """Pearson's chi-square goodness of fit; p-value from the regularised upper gamma."""
    keep = probs > 0
    assert counts[~keep].sum() == 0, "sampled a cell of probability 0"
    n = counts.sum()
    expected = n * probs[keep]
    stat = ((counts[keep] - expected) ** 2 / expected).sum()
    dof = int(keep.sum()) - 1
    return torch.special.gammaincc(torch.tensor(dof / 2, dtype=torch.float64), stat / 2).item()


def trained_elo() -> EloCurriculum:
    grid = build_grid(compose(), "cpu")
    cur = EloCurriculum(
        grid, k=64.0, tau=0.5, delta=1.0, alpha=1.8, beta=5.0, initial_rating=1000.0, new_task_rating="parent",
        policy_score="mean_win", participants="played", seed=3, device="cpu",
    )  # fmt: skip
    g = torch.Generator().manual_seed(7)
    for _ in range(30):
        idx, cmd = cur.sample(256)
        # Success falls with |v_x|: the ratings spread out and PFSP becomes far from uniform.
        cur.record(idx, torch.rand(256, generator=g) < torch.exp(-cmd[:, 0].abs()))
        cur.update()
    return cur


@pytest.mark.parametrize("make", ["elo", "grid"])
def test_sampled_cells_follow_probabilities(make):
    if make == "elo":
        cur = trained_elo()
    else:
        grid = build_grid(compose(), "cpu")
        cur = GridCurriculum(grid, increment=0.2, seed=1, device="cpu")
        cell = int(torch.nonzero(cur.active)[0])
        cur.record(torch.tensor([cell]), torch.tensor([True]))
        cur.update()  # neighbours at 0.2, the initial cells at 1: a non-uniform target
    probs = cur.probabilities()
    assert probs.max() / probs[probs > 0].min() > 2, "test needs a non-uniform distribution"
    counts = torch.zeros_like(probs)
    for _ in range(20):
        idx, _ = cur.sample(5000)
        counts += torch.bincount(idx, minlength=len(probs)).double()
    assert chi_square_p(counts, probs) > ALPHA
    # Power: the same counts against the uniform distribution over the support are rejected.
    uniform = (probs > 0).double() / (probs > 0).sum()
    assert chi_square_p(counts, uniform) < 1e-12


@pytest.mark.parametrize("stage", [1, 2, 3])
def test_table1_stage_mixtures(stage):
    payload = build_payload_curriculum(compose(["payload=staged"]), "cpu")
    payload._set_stage(stage - 1)  # stage selection itself is tested in test_curriculum_payload
    m = payload.sample(60000).double()
    assert payload.stage == stage
    # Table I: the share of each range per stage.
    shares = {1: [1.0], 2: [1 / 3, 2 / 3], 3: [1 / 6, 2 / 6, 3 / 6]}[stage]
    edges = torch.tensor([0.0, 4.0, 8.0, 12.0], dtype=torch.float64)
    counts = torch.histogram(m, bins=edges).hist[: len(shares)]
    assert counts.sum() == len(m), "a mass outside the stage's ranges"
    if len(shares) > 1:
        assert chi_square_p(counts, torch.tensor(shares, dtype=torch.float64)) > ALPHA
    # Uniform inside [0, 4]: its mean is 2 ± 4/√12/√n.
    low = m[m < 4]
    assert low.mean().item() == pytest.approx(2.0, abs=5 * (4 / 12**0.5) / len(low) ** 0.5)
