"""Payload curricula: Eq 10 stage advance, fixed and none."""

import math

import pytest
import torch

from ahc.config import compose
from ahc.curriculum.factory import build_payload_curriculum
from ahc.curriculum.payload import StagedPayload

STAGES = [([[0.0, 4.0]], [1.0]), ([[0.0, 4.0], [4.0, 8.0]], [0.5, 0.5]), ([[8.0, 9.0]], [1.0])]


def staged(window=4, win_rate=0.6, epsilon=0.01, statistic="eq10", num_tasks=2):
    return StagedPayload(
        STAGES,
        win_rate=win_rate,
        window=window,
        epsilon=epsilon,
        statistic=statistic,
        num_tasks=num_tasks,
        seed=0,
        device="cpu",
    )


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


def batch(wins, games, active=None):
    wins = torch.tensor(wins, dtype=torch.float64)
    games = torch.tensor(games, dtype=torch.float64)
    active = torch.ones_like(wins, dtype=torch.bool) if active is None else torch.tensor(active)
    return {"wins": wins, "games": games, "active": active}


def smoothed_step(p, wins, games, active=None, vmax=1.0):
    summary = {"mean_win_rate": torch.tensor(math.nan), "max_vx": torch.tensor(vmax, dtype=torch.float64)}
    return p.step(summary, batch(wins, games, active))


def test_smoothed_statistic_keeps_a_task_that_is_no_longer_played():
    # Task 0 mastered (10/10), task 1 lost (0/10); then only task 1 is played. Eq 10 per batch
    # would read 0 in the second iteration; the smoothed statistic still counts task 0 at 1.0.
    p = staged(window=2, statistic="smoothed")
    smoothed_step(p, [10, 0], [10, 10])
    assert p.win_statistic() == pytest.approx(0.5)
    smoothed_step(p, [0, 0], [0, 10])
    assert p.win_statistic() == pytest.approx(0.5)


def test_smoothed_statistic_weights_past_iterations_by_one_minus_one_over_window():
    # ΔT = 2: weight 1/2 per iteration of age. 0/4 then 4/4: (0·½ + 4) / (4·½ + 4) = 2/3.
    p = staged(window=2, statistic="smoothed", num_tasks=1)
    smoothed_step(p, [0.0], [4.0])
    smoothed_step(p, [4.0], [4.0])
    assert p.win_statistic() == pytest.approx(2 / 3)


def test_smoothed_statistic_ignores_inactive_and_unplayed_tasks():
    p = staged(window=2, statistic="smoothed", num_tasks=3)
    smoothed_step(p, [1, 0, 0], [1, 5, 0], active=[True, False, True])
    # Task 1 is inactive, task 2 has never been played: only task 0 counts.
    assert p.win_statistic() == pytest.approx(1.0)
    p = staged(window=2, statistic="smoothed")
    smoothed_step(p, [0, 0], [0, 0])
    assert math.isnan(p.win_statistic())


def test_smoothed_statistic_advances_and_survives_a_state_round_trip():
    p = staged(window=3, statistic="smoothed")
    results = [smoothed_step(p, [8, 1], [10, 1]) for _ in range(4)]
    assert results == [False, False, False, True] and p.stage == 2
    q = staged(window=3, statistic="smoothed")
    q.load_state_dict(p.state_dict())
    assert q.win_statistic() == p.win_statistic() and q.stage == 2
    for _ in range(4):
        assert smoothed_step(p, [0, 1], [10, 1]) == smoothed_step(q, [0, 1], [10, 1])
    assert q.win_statistic() == pytest.approx(p.win_statistic())


def test_per_task_counts_have_the_grids_size_from_the_start():
    """The counts exist before the first batch (a CUDA graph records their addresses) and keep
    their storage through a state round trip; a batch or a checkpoint of another grid is refused."""
    p = staged(window=2, statistic="smoothed", num_tasks=3)
    wins = p.state_dict()["task_wins"]
    assert wins.shape == (3,) and not wins.any()
    storage = p._task_wins.data_ptr()
    smoothed_step(p, [1, 0, 0], [1, 1, 0])
    q = staged(window=2, statistic="smoothed", num_tasks=3)
    q_storage = q._task_wins.data_ptr()
    q.load_state_dict(p.state_dict())
    assert p._task_wins.data_ptr() == storage and q._task_wins.data_ptr() == q_storage
    assert q.state_dict()["task_games"].tolist() == [1.0, 1.0, 0.0]
    with pytest.raises(ValueError, match="a batch of 2 tasks; this payload curriculum counts 3"):
        smoothed_step(p, [1, 0], [1, 1])
    with pytest.raises(ValueError, match="counts 3 tasks, this grid has 2"):
        staged(statistic="smoothed", num_tasks=2).load_state_dict(p.state_dict())


def test_won_statistic_leaves_out_the_never_won_ring():
    """A mastered core and a ring opened by the wins next door that the policy never wins:
    `smoothed` averages the ring's zeros in, `won` only the tasks won in the window."""
    # Tasks 0-1: the core, 9/10 and 7/10; 2-4: the ring, played, never won; 5: inactive.
    wins, games = [9, 7, 0, 0, 0, 3], [10, 10, 2, 1, 3, 3]
    active = [True] * 5 + [False]
    both = {s: staged(window=2, statistic=s, num_tasks=6) for s in ("smoothed", "won")}
    for p in both.values():
        smoothed_step(p, wins, games, active)
    assert both["smoothed"].win_statistic() == pytest.approx((0.9 + 0.7) / 5)
    assert both["won"].win_statistic() == pytest.approx(0.8)
    # Nothing won yet: no task counts.
    p = staged(window=2, statistic="won")
    smoothed_step(p, [0, 0], [4, 4])
    assert math.isnan(p.win_statistic())


def test_won_statistic_forgets_a_win_older_than_the_window():
    # ΔT = 4: a task won once counts while its decayed win is >= (3/4)^4, i.e. for ΔT iterations.
    p = staged(window=4, statistic="won")
    smoothed_step(p, [4, 1], [4, 4])
    for _ in range(3):
        smoothed_step(p, [4, 0], [4, 4])
    rate = float(p._task_wins[1] / p._task_games[1])
    assert 0 < rate < 0.1 and p.win_statistic() == pytest.approx((1.0 + rate) / 2)
    for _ in range(2):
        smoothed_step(p, [4, 0], [4, 4])
    assert p.win_statistic() == pytest.approx(1.0)


def test_won_statistic_holds_a_learner_still_improving_on_its_core():
    """v_max stalled (Eq 10's ε test holds) and the frontier ring never won, but the core's win
    rate still rising from 0.1 towards 0.8: no stage until the core passes c, then one."""
    p = staged(window=5, win_rate=0.45, statistic="won", num_tasks=4)
    rates = [0.1 + 0.7 * i / 59 for i in range(60)]
    results = [smoothed_step(p, [20 * r, 20 * r, 0, 0], [20, 20, 3, 3]) for r in rates]
    first = results.index(True)
    assert not any(results[:first]) and p.stage >= 2
    # The decayed rate over the window lags the current one; it first exceeds c there.
    assert rates[first] > 0.45 and p.saturated()[1]


def test_smoothed_statistic_needs_the_batch():
    p = staged(statistic="smoothed")
    with pytest.raises(ValueError, match="last batch"):
        feed(p, 0.9, 1.0)


@pytest.mark.parametrize("matchups", [50, 400, 1600])
@pytest.mark.parametrize("curriculum", ["elo", "grid"])
def test_both_curricula_reach_every_stage_at_any_matchup_count(curriculum, matchups):
    """The default saturation test, driven by the synthetic learner (payloads cost it speed):
    stage 3 within 3000 iterations at 50, 400 and 1600 matchups per iteration."""
    from ahc.curriculum.demo import SyntheticLearner, simulate
    from ahc.curriculum.factory import build_grid, elo_schedule, velocity_curriculum_from

    cfg = compose(
        [
            "+demo=synthetic",
            f"curriculum={curriculum}",
            f"demo.envs_per_iteration={matchups}",
            "demo.iterations=3000",
            "payload.advance.window=200",
        ]
    )
    assert cfg.payload.advance.statistic == "smoothed"
    grid = build_grid(cfg, "cpu")
    schedule = elo_schedule(cfg.curriculum, cfg) if curriculum == "elo" else None
    velocity = velocity_curriculum_from(cfg.curriculum, grid, seed=1, schedule=schedule)
    payload = build_payload_curriculum(cfg, "cpu")
    learner = SyntheticLearner(grid, cfg.demo.learner, seed=2)
    edges = torch.linspace(-2.0, 4.0, 7, dtype=torch.float64)
    trace = simulate(velocity, learner, cfg.demo, edges, curriculum, lambda: None, payload)
    stages = trace.payload_stage
    first = {s: stages.index(s) + 1 for s in (2, 3) if s in stages}
    assert set(first) == {2, 3}, f"stages reached: {sorted(set(stages))}"
    # Each stage shows its own ΔT iterations of saturation before the next.
    assert first[3] - first[2] >= 200
    # Advancing needed a stalled frontier and a held area, not just time.
    # (against the c the curriculum compares, Eq 10's scaled by the gate's share under `follow`)
    assert trace.payload_win_stat[first[2] - 1] > payload.win_rate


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


def test_the_following_gate_scales_c_by_the_share_it_rejects():
    from ahc.curriculum.factory import stage_win_rate

    cfg = compose()
    share, c = float(cfg.gate.reject_share), float(cfg.payload.advance.win_rate)
    assert build_payload_curriculum(cfg, "cpu").win_rate == pytest.approx(c * (1 - share))
    # No energy test, or fixed thresholds: c as written.
    for overrides in (["gate=off"], ["gate=reward_only"], ["gate.threshold=fixed"]):
        assert stage_win_rate(compose(overrides)) == c, overrides
