"""Elo update (Eqs 2–6) and PFSP sampling (Eqs 7–9): hand-computed numbers and invariants."""

import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ahc.curriculum.command_grid import CommandGrid, GridSpec
from ahc.curriculum.elo import (
    EloCurriculum,
    actual_scores,
    elo_update,
    expected_scores,
    pfsp_probabilities,
    smoothed_win_rate,
)

f64 = torch.float64

# Two tasks and the policy: ratings [1000, 1100 | 1000], the policy won 3 of 4 against task 1
# and 0 of 2 against task 2; K = 16, τ = 0.5, δ = 1. Worked by hand with math.exp/10**x:
#   Eq 2  s = [(3+1)/(4+2), (0+1)/(2+2)] = [2/3, 1/4];  Eq 3 q = [1/3, 3/4]
#   mean_win: q_p = (2/3 + 1/4)/2 = 0.458333…;  paper: q_p = (1/3 + 3/4)/2 = 0.541666…
#   Eq 4  S = exp(q/τ) / Σ exp(q/τ)
#   Eq 5  σ(1000 vs 1100) = 1/(1 + 10^0.25) = 0.359935;  pairs = 3
#         E = [(0.359935 + 0.5)/3, (0.640065·2)/3, (0.5 + 0.359935)/3]
#   Eq 6  R += 16·2·(S − E)
RATINGS = torch.tensor([1000.0, 1100.0, 1000.0], dtype=f64)
WINS = torch.tensor([3.0, 0.0], dtype=f64)
GAMES = torch.tensor([4.0, 2.0], dtype=f64)
S_MEAN_WIN = [0.2181024460, 0.5018484699, 0.2800490841]
S_PAPER = [0.2075604867, 0.4775916759, 0.3148478374]
E_HAND = [0.2866450001, 0.4267099999, 0.2866450001]
NEW_MEAN_WIN = [997.80663827, 1102.40443104, 999.78893069]
NEW_PAPER = [997.46929557, 1101.62821363, 1000.90249079]


def test_eq2_smoothed_win_rate_by_hand():
    s = smoothed_win_rate(WINS, GAMES, delta=1.0)
    assert s.tolist() == pytest.approx([2 / 3, 1 / 4], abs=1e-15)
    # An unplayed task sits at 1/2 for any δ > 0 (Eq 2 with no games).
    assert smoothed_win_rate(torch.zeros(1), torch.zeros(1), delta=0.3).item() == 0.5


@pytest.mark.parametrize(("mode", "expected"), [("mean_win", S_MEAN_WIN), ("paper", S_PAPER)])
def test_eq3_eq4_scores_by_hand(mode, expected):
    s = smoothed_win_rate(WINS, GAMES, 1.0)
    score = actual_scores(s, torch.ones(2, dtype=torch.bool), tau=0.5, policy_score=mode)
    assert score.tolist() == pytest.approx(expected, abs=1e-9)


def test_eq5_expected_scores_by_hand():
    e = expected_scores(RATINGS, torch.ones(3, dtype=torch.bool))
    assert e.tolist() == pytest.approx(E_HAND, abs=1e-9)
    assert e.sum().item() == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(("mode", "expected"), [("mean_win", NEW_MEAN_WIN), ("paper", NEW_PAPER)])
def test_eq6_update_by_hand(mode, expected):
    new = elo_update(RATINGS, WINS, GAMES, k=16.0, tau=0.5, delta=1.0, policy_score=mode)
    assert new.tolist() == pytest.approx(expected, abs=1e-7)


def test_bad_policy_score_and_shapes():
    with pytest.raises(ValueError, match="policy_score"):
        elo_update(RATINGS, WINS, GAMES, k=16.0, tau=0.5, delta=1.0, policy_score="nope")
    with pytest.raises(ValueError, match="N\\+1"):
        elo_update(RATINGS[:2], WINS, GAMES, k=16.0, tau=0.5, delta=1.0)


@st.composite
def batches(draw):
    n = draw(st.integers(1, 12))
    ratings = draw(st.lists(st.floats(-3000, 5000), min_size=n + 1, max_size=n + 1))
    games = draw(st.lists(st.integers(0, 50), min_size=n, max_size=n))
    wins = [draw(st.integers(0, g)) for g in games]
    k = draw(st.floats(0.1, 128))
    tau = draw(st.floats(0.05, 5))
    delta = draw(st.floats(0.01, 5))
    mode = draw(st.sampled_from(["mean_win", "paper"]))
    t = lambda x: torch.tensor(x, dtype=f64)  # noqa: E731
    return t(ratings), t(wins), t(games), k, tau, delta, mode


@settings(max_examples=150, deadline=None)
@given(batches())
def test_update_is_zero_sum(batch):
    ratings, wins, games, k, tau, delta, mode = batch
    new = elo_update(ratings, wins, games, k=k, tau=tau, delta=delta, policy_score=mode)
    assert torch.isfinite(new).all()
    # Σ S = Σ E = 1 exactly in exact arithmetic; float64 leaves ~1e-13 of K·N.
    assert (new - ratings).sum().item() == pytest.approx(0.0, abs=1e-9 * k * len(wins))


@settings(max_examples=100, deadline=None)
@given(
    st.floats(0, 3000),
    st.floats(0, 3000),
    st.integers(0, 30),
    st.integers(0, 30),
    st.floats(0.05, 3),
    st.floats(1, 64),
)
def test_two_players_is_classical_elo(r_task, r_policy, wins, extra, tau, k):
    """N + 1 = 2 with the mean_win reading: E_p is the classical expectation exactly, and the
    update is ΔR_p = K(S_p − E_p) = −ΔR_task with S_p = σ((2 s − 1)/τ), s the smoothed win rate.
    That is classical Elo with the game's result replaced by S_p (derivation: q_p = s, q_1 = 1 − s,
    so S_p = e^{s/τ}/(e^{s/τ} + e^{(1−s)/τ}) = σ((2s − 1)/τ); Eq 5 with N = 1 divides by 1)."""
    games = wins + extra
    ratings = torch.tensor([r_task, r_policy], dtype=f64)
    new = elo_update(
        ratings, torch.tensor([wins], dtype=f64), torch.tensor([games], dtype=f64), k=k, tau=tau, delta=1.0
    )
    e_policy = 1.0 / (1.0 + 10 ** ((r_task - r_policy) / 400))
    s = (wins + 1.0) / (games + 2.0)
    s_policy = 1.0 / (1.0 + math.exp(-(2 * s - 1) / tau))
    assert new[1].item() - r_policy == pytest.approx(k * (s_policy - e_policy), abs=1e-9)
    assert new[0].item() - r_task == pytest.approx(-k * (s_policy - e_policy), abs=1e-9)


def test_two_players_draw_and_low_temperature_win_are_classical_exactly():
    r = torch.tensor([1100.0, 1000.0], dtype=f64)
    e_policy = 1.0 / (1.0 + 10 ** (100 / 400))
    # A drawn batch (s = 1/2): S_p = 1/2 for every τ, the classical draw update.
    draw = elo_update(
        r, torch.tensor([2.0], dtype=f64), torch.tensor([4.0], dtype=f64), k=32.0, tau=0.5, delta=1.0
    )
    assert draw[1].item() - 1000.0 == pytest.approx(32.0 * (0.5 - e_policy), abs=1e-12)
    # A won game with δ → 0 and τ → 0: S_p → 1, the classical win update K(1 − E_p).
    win = elo_update(
        r, torch.tensor([1.0], dtype=f64), torch.tensor([1.0], dtype=f64), k=32.0, tau=0.01, delta=1e-6
    )
    assert win[1].item() - 1000.0 == pytest.approx(32.0 * (1.0 - e_policy), abs=1e-9)


def test_paper_reading_credits_the_policy_a_draw_whatever_happens():
    """Eq 3 as printed, with N = 1, q_p = q_1, so S_p = 1/2: a policy rated above
    the task loses rating after winning every game, the wrong way."""
    r = torch.tensor([1000.0, 1200.0], dtype=f64)
    games = torch.tensor([10.0], dtype=f64)
    paper = elo_update(r, games, games, k=16.0, tau=0.5, delta=1.0, policy_score="paper")
    e_policy = 1.0 / (1.0 + 10 ** (-200 / 400))
    assert paper[1].item() - 1200.0 == pytest.approx(16.0 * (0.5 - e_policy), abs=1e-12)
    assert paper[1].item() < 1200.0
    fixed = elo_update(r, games, games, k=16.0, tau=0.5, delta=1.0, policy_score="mean_win")
    assert fixed[1].item() > 1200.0


# --- PFSP (Eqs 7–9) ----------------------------------------------------------------------


def test_pfsp_by_hand():
    # Tasks at 1000, 1200, 800 against a policy at 1000. Eq 7 e = 1/(1 + 10^((1000 − R_i)/400))
    # = [0.5, 0.7597469, 0.2402531]; f ∝ e^0.8 (1 − e)^4, normalised (B(α, β) cancels).
    p = pfsp_probabilities(torch.tensor([1000.0, 1200.0, 800.0]), 1000.0, alpha=1.8, beta=5.0)
    assert p.dtype == f64
    assert p.tolist() == pytest.approx([0.2475009122, 0.0184387617, 0.7340603261], abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.floats(-1e5, 1e5), min_size=1, max_size=40),
    st.floats(-1e5, 1e5),
    st.floats(0.1, 10),
    st.floats(0.1, 10),
)
def test_pfsp_is_a_distribution(ratings, policy, alpha, beta):
    p = pfsp_probabilities(torch.tensor(ratings, dtype=f64), policy, alpha=alpha, beta=beta)
    assert torch.isfinite(p).all() and (p >= 0).all()
    assert p.sum().item() == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(("alpha", "beta"), [(1.8, 5.0), (3.0, 3.0), (5.0, 2.0)])
def test_pfsp_peaks_at_the_beta_mode(alpha, beta):
    e = torch.linspace(0.001, 0.999, 999, dtype=f64)
    # Ratings whose Eq 7 expected score is exactly e: R_i = R_p + 400·log10(e/(1 − e)).
    ratings = 1000.0 + 400.0 * torch.log10(e / (1 - e))
    p = pfsp_probabilities(ratings, 1000.0, alpha=alpha, beta=beta)
    mode = (alpha - 1) / (alpha + beta - 2)
    assert e[p.argmax()].item() == pytest.approx(mode, abs=0.001)


def test_pfsp_degenerate_cases():
    # Gaps of a million points: e rounds to 0 or 1 in float64, log space still ranks them.
    p = pfsp_probabilities(torch.tensor([-1e6, 1e6, 900.0], dtype=f64), 1000.0, alpha=1.8, beta=5.0)
    assert p.sum().item() == pytest.approx(1.0) and p[2].item() == pytest.approx(1.0)
    # No finite weight at all: uniform.
    p = pfsp_probabilities(torch.tensor([math.nan, math.inf], dtype=f64), 1000.0, alpha=1.8, beta=5.0)
    assert p.tolist() == [0.5, 0.5]
    # α = β = 1 is the uniform Beta.
    p = pfsp_probabilities(torch.tensor([0.0, 500.0, 3000.0], dtype=f64), 1000.0, alpha=1.0, beta=1.0)
    assert p.tolist() == pytest.approx([1 / 3] * 3, abs=1e-15)


# --- EloCurriculum ------------------------------------------------------------------------


def small_grid() -> CommandGrid:
    # 6 × 4 cells of 0.5, initial box = the 2 × 2 centre cells.
    spec = GridSpec((-1.5, 1.5), (-1.0, 1.0), (0.5, 0.5), (-0.5, 0.5), (-0.5, 0.5), (-0.5, 0.5))
    return CommandGrid(spec)


def elo(grid, **kw) -> EloCurriculum:
    base = dict(k=16.0, tau=0.5, delta=1.0, alpha=1.8, beta=5.0, initial_rating=1000.0)
    base.update(
        new_task_rating="initial", policy_score="mean_win", participants="played", seed=0, device="cpu"
    )
    base.update(kw)
    return EloCurriculum(grid, **base)


def test_curriculum_update_equals_functional_core_on_the_played_tasks():
    grid = small_grid()
    cur = elo(grid)
    active = torch.nonzero(cur.active).squeeze(1)
    played = active[:3]
    cur.record(played.repeat(3), torch.tensor([True, False, False] * 3))
    before = cur.ratings.clone()
    cur.update()
    sub = torch.cat([before[played], before[-1:]])
    expected = elo_update(
        sub,
        torch.tensor([3.0, 0.0, 0.0], dtype=f64),
        torch.full((3,), 3.0, dtype=f64),
        k=16.0,
        tau=0.5,
        delta=1.0,
    )
    assert cur.ratings[played].tolist() == pytest.approx(expected[:3].tolist(), abs=1e-10)
    assert cur.ratings[-1].item() == pytest.approx(expected[3].item(), abs=1e-10)
    untouched = torch.ones(grid.n_cells, dtype=torch.bool)
    untouched[played] = False
    assert torch.equal(cur.ratings[:-1][untouched], before[:-1][untouched])


def test_participants_active_plays_unplayed_tasks_at_one_half():
    grid = small_grid()
    cur = elo(grid, participants="active")
    active = torch.nonzero(cur.active).squeeze(1)
    cur.record(active[:1], torch.tensor([True]))
    before = cur.ratings.clone()
    cur.update()
    n = len(active)
    wins = torch.zeros(n, dtype=f64)
    games = torch.zeros(n, dtype=f64)
    wins[0] = games[0] = 1.0
    expected = elo_update(torch.cat([before[active], before[-1:]]), wins, games, k=16.0, tau=0.5, delta=1.0)
    assert cur.ratings[active].tolist() == pytest.approx(expected[:n].tolist(), abs=1e-10)


def test_expansion_activates_exactly_the_neighbours_of_successes():
    grid = small_grid()
    cur = elo(grid)
    start = cur.active.clone()
    cell = int(torch.nonzero(start)[0])  # a corner of the initial 2 × 2 box
    other = int(torch.nonzero(start)[1])
    cur.record(torch.tensor([cell, other]), torch.tensor([True, False]))
    out = cur.update()
    expected = start.clone()
    expected[grid.neighbours(cell)] = True
    assert torch.equal(cur.active, expected)
    assert out["new_tasks"].item() == int((expected & ~start).sum())


@pytest.mark.parametrize("mode", ["parent", "policy", "initial"])
def test_new_task_rating(mode):
    grid = small_grid()
    cur = elo(grid, new_task_rating=mode, initial_rating=1500.0)
    cell = int(torch.nonzero(cur.active)[0])
    cur.record(torch.tensor([cell] * 4), torch.tensor([True, True, True, False]))
    before_active = cur.active.clone()
    cur.update()
    new = cur.active & ~before_active
    assert new.any()
    want = {
        "parent": cur.ratings[cell],
        "policy": cur.ratings[-1],
        "initial": torch.tensor(1500.0, dtype=f64),
    }[mode]
    assert torch.allclose(cur.ratings[:-1][new], want.expand(int(new.sum())))


def test_parent_rating_is_the_mean_of_the_parents():
    grid = small_grid()
    cur = elo(grid, new_task_rating="parent")
    a, b = (int(c) for c in torch.nonzero(cur.active)[:2])  # (−0.25, −0.25) and (−0.25, 0.25)
    cur.ratings[a], cur.ratings[b] = 900.0, 1300.0
    cur.record(torch.tensor([a, b]), torch.tensor([True, True]))
    before_active = cur.active.clone()
    cur.update()
    both = set(grid.neighbours(a)) & set(grid.neighbours(b))
    only_a = set(grid.neighbours(a)) - set(grid.neighbours(b)) - {b}
    shared_new = [c for c in both if not before_active[c]]
    a_new = [c for c in only_a if not before_active[c]]
    assert shared_new and a_new
    ra, rb = cur.ratings[a].item(), cur.ratings[b].item()
    for c in shared_new:
        assert cur.ratings[c].item() == pytest.approx((ra + rb) / 2)
    for c in a_new:
        assert cur.ratings[c].item() == pytest.approx(ra)


def test_probabilities_are_pfsp_over_active_cells():
    grid = small_grid()
    cur = elo(grid)
    cur.record(torch.nonzero(cur.active).squeeze(1), torch.tensor([True, False, True, True]))
    cur.update()
    p = cur.probabilities()
    assert (p[~cur.active] == 0).all()
    ref = pfsp_probabilities(cur.ratings[:-1][cur.active], cur.ratings[-1], alpha=1.8, beta=5.0)
    assert p[cur.active].tolist() == pytest.approx(ref.tolist(), abs=1e-12)


def test_empty_batch_changes_nothing():
    cur = elo(small_grid())
    before = cur.ratings.clone()
    cur.update()
    assert torch.equal(before, cur.ratings)
    assert math.isnan(cur.summary()["mean_win_rate"].item())


def test_a_windowed_update_rates_the_windows_matchups_once_and_expands_every_iteration():
    grid = small_grid()
    cur, ref = elo(grid, update_every=3), elo(grid)
    active = torch.nonzero(cur.active).squeeze(1)
    before = cur.ratings.clone()
    batches = [(active[:2], torch.tensor([True, False])), (active[1:3], torch.tensor([False, False])),
               (active[:1], torch.tensor([False]))]  # fmt: skip
    for i, (cells, won) in enumerate(batches):
        cur.record(cells, won)
        out = cur.update()
        if i == 0:  # the first iteration's win opened its neighbours at once
            assert cur.active.sum() > len(active) and out["participants"].item() == 0
        if i < 2:
            assert torch.equal(cur.ratings[active], before[active]), "no rating moves inside the window"
    # The third update rates the window's six matchups as one batch, as a per-iteration update
    # would rate them all arriving in one iteration.
    for cells, won in batches:
        ref.record(cells, won)
    ref.active.copy_(cur.active)
    ref.update()
    assert cur.ratings[active].tolist() == pytest.approx(ref.ratings[active].tolist(), abs=1e-10)
    assert cur.ratings[-1].item() == pytest.approx(ref.ratings[-1].item(), abs=1e-10)
    with pytest.raises(ValueError, match="update_every"):
        elo(grid, update_every=0)


def test_auto_k_keeps_the_gain_margin_at_the_presets_delay():
    from ahc.config import compose
    from ahc.curriculum.factory import elo_schedule, segment_iterations

    def schedule(*overrides):
        cfg = compose(list(overrides))
        return elo_schedule(cfg.curriculum, cfg), segment_iterations(cfg)

    # 10 s segments of 24 × 20 ms iterations: 20.8 iterations, a lag of 21 updates.
    (k, every), d = schedule()
    node = compose().curriculum
    margin, gain = node.gain_margin, node.loop_gain
    assert d == 21 and every == 1
    assert k == pytest.approx(2 * math.cos(21 * math.pi / 43) / (margin * gain))
    assert 3.5 < k < 5.5
    # Half the delay (5 s segments, or 48-step iterations), about twice the gain.
    for overrides in (["env.resample_s=5"], ["algo.num_steps=48"]):
        (k2, _), d2 = schedule(*overrides)
        assert d2 == 10 and k2 == pytest.approx(2 * math.cos(11 * math.pi / 23) / (margin * gain))
    # One update per generation: a lag of one update, stable while g·K < 1.
    (k3, every3), _ = schedule("curriculum.update_every=segment")
    assert every3 == 21 and k3 == pytest.approx(1 / (margin * gain))
    # The first study's update, by name and in its preset.
    for overrides in (["curriculum.k=64"], ["experiment=study"]):
        assert schedule(*overrides)[0] == (64.0, 1)
