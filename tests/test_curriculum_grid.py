"""The command grid, the WTW grid curriculum (Eq 1) and the uniform control."""

import functools

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ahc.config import compose
from ahc.curriculum.command_grid import CommandGrid, GridSpec
from ahc.curriculum.factory import build_grid, build_velocity_curriculum
from ahc.curriculum.grid import GridCurriculum
from ahc.curriculum.options import VELOCITY_CURRICULA
from ahc.curriculum.uniform import UniformCurriculum


@functools.cache
def default_grid() -> CommandGrid:
    return build_grid(compose(), "cpu")


@pytest.fixture
def grid():
    return default_grid()


def test_default_grid_matches_spec(grid):
    # conf/config.yaml commands: v_x ∈ [−2, 4], ω_z ∈ [−3, 3] at 0.5 × 0.5 → 12 × 12 cells; initially |v_x|, |ω_z| <= 1.
    assert (grid.n_vx, grid.n_wz, grid.n_cells) == (12, 12, 144)
    assert grid.cell_area == 0.25
    assert grid.vx_centres[0].item() == -1.75 and grid.vx_centres[-1].item() == 3.75
    assert grid.wz_centres[0].item() == -2.75 and grid.wz_centres[-1].item() == 2.75
    init = grid.centres[grid.initial_active]
    assert len(init) == 16
    assert sorted(set(init[:, 0].tolist())) == [-0.75, -0.25, 0.25, 0.75]
    assert sorted(set(init[:, 1].tolist())) == [-0.75, -0.25, 0.25, 0.75]


def test_neighbour_counts(grid):
    corner, edge, interior = 0, 5, 5 * 12 + 5
    assert grid.neighbours(corner) == [1, 12, 13]
    assert len(grid.neighbours(edge)) == 5
    assert grid.neighbours(interior) == [52, 53, 54, 64, 66, 76, 77, 78]


def test_non_whole_grid_is_refused():
    with pytest.raises(ValueError, match="whole number"):
        CommandGrid(GridSpec((-2.0, 4.1), (-3.0, 3.0), (0.5, 0.5), (-1, 1), (-1, 1), (-0.5, 0.5)))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 143), st.integers(0, 2**31))
def test_sampling_is_inside_the_cell(cell, seed):
    grid = default_grid()
    g = torch.Generator().manual_seed(seed)
    cmd = grid.in_cells(torch.full((64,), cell), torch.rand((64, 3), generator=g)).double()
    lo_vx, lo_wz = grid.centres[cell] - torch.tensor([0.25, 0.25], dtype=torch.float64)
    assert ((cmd[:, 0] >= lo_vx - 1e-6) & (cmd[:, 0] <= lo_vx + 0.5 + 1e-6)).all()
    assert ((cmd[:, 2] >= lo_wz - 1e-6) & (cmd[:, 2] <= lo_wz + 0.5 + 1e-6)).all()
    assert ((cmd[:, 1] >= -0.5) & (cmd[:, 1] <= 0.5)).all()
    assert (grid.cell_of(cmd[:, 0], cmd[:, 2]) == cell).float().mean() > 0.99  # edges may round


def test_in_cell_sampling_is_uniform(grid):
    g = torch.Generator().manual_seed(0)
    cmd = grid.in_cells(torch.full((40000,), 77), torch.rand((40000, 3), generator=g)).double()
    # Uniform on [a, a + 0.5]: mean a + 0.25, variance 0.5²/12; standard error of the mean
    # 0.144/√40000 = 7e-4, so 5e-3 is 7 standard errors.
    cx, cz = grid.centres[77].tolist()
    assert cmd[:, 0].mean().item() == pytest.approx(cx, abs=5e-3)
    assert cmd[:, 2].mean().item() == pytest.approx(cz, abs=5e-3)
    assert cmd[:, 0].var().item() == pytest.approx(0.25 / 12, rel=0.05)
    assert cmd[:, 1].var().item() == pytest.approx(1.0 / 12, rel=0.05)


def reference_expand(grid, seeds):
    out = set()
    for c in torch.nonzero(seeds).squeeze(1).tolist():
        i, j = divmod(c, grid.n_wz)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                if 0 <= i + di < grid.n_vx and 0 <= j + dj < grid.n_wz:
                    out.add((i + di) * grid.n_wz + j + dj)
    return out


@settings(max_examples=80, deadline=None)
@given(st.lists(st.integers(0, 143), max_size=20))
def test_expand_is_exactly_the_3x3_blocks_inside_the_limits(cells):
    grid = default_grid()
    seeds = torch.zeros(grid.n_cells, dtype=torch.bool)
    seeds[cells] = True
    got = set(torch.nonzero(grid.expand(seeds)).squeeze(1).tolist())
    assert got == reference_expand(grid, seeds)
    assert all(0 <= c < grid.n_cells for c in got)


def test_grid_curriculum_eq1_sets_cell_and_neighbours_to_one(grid):
    cur = GridCurriculum(grid, increment=1.0, rule="once", seed=0, device="cpu")
    assert torch.equal(cur.weights > 0, grid.initial_active)
    cell = int(torch.nonzero(grid.initial_active)[0])
    cur.record(torch.tensor([cell]), torch.tensor([True]))
    cur.update()
    expected = grid.initial_active.clone()
    expected[grid.neighbours(cell)] = True
    assert torch.equal(cur.active, expected)
    assert set(cur.weights.unique().tolist()) == {0.0, 1.0}
    assert cur.probabilities()[expected].tolist() == pytest.approx(
        [1 / int(expected.sum())] * int(expected.sum())
    )


@pytest.mark.parametrize("rule", ["wtw", "once"])
def test_grid_weights_never_decay(grid, rule):
    cur = GridCurriculum(grid, increment=0.2, rule=rule, seed=0, device="cpu")
    before = cur.weights.clone()
    active = torch.nonzero(cur.active).squeeze(1)
    for _ in range(5):
        cur.record(active, torch.zeros(len(active), dtype=torch.bool))
        cur.update()
    assert torch.equal(cur.weights, before)


def test_once_rule_adds_the_increment_once_per_update(grid):
    cur = GridCurriculum(grid, increment=0.2, rule="once", seed=0, device="cpu")
    cell = int(torch.nonzero(grid.initial_active)[0])
    outside = [c for c in grid.neighbours(cell) if not grid.initial_active[c]][0]
    cur.record(torch.tensor([cell, cell, cell]), torch.tensor([True, True, True]))
    cur.update()
    assert cur.weights[outside].item() == pytest.approx(0.2)


def edge_cell(grid):
    """An initially active cell at the edge of the initial box and one of its outside neighbours."""
    for cell in torch.nonzero(grid.initial_active).squeeze(1).tolist():
        outside = [c for c in grid.neighbours(cell) if not grid.initial_active[c]]
        if outside:
            return cell, outside[0]
    raise AssertionError("no edge cell")


def test_wtw_rule_by_hand(grid):
    """WTW's RewardThresholdCurriculum.update, worked by hand for the default 0.5 grid.

    One resample step finishes three successful matchups on cell c (an edge cell of the initial
    box, weight 1) and one failed one; o is an outside neighbour of c (weight 0). WTW first
    raises the successful cells once (fancy-indexed: c → min(1 + 0.2, 1) = 1), then, per
    successful matchup, raises c's 3×3 block: o → 0.2, 0.4, 0.6.
    """
    cur = GridCurriculum(grid, increment=0.2, rule="wtw", seed=0, device="cpu")
    c, o = edge_cell(grid)
    cur.record(torch.tensor([c, c, c, c]), torch.tensor([True, True, True, False]))
    cur.update()
    assert cur.weights[o].item() == pytest.approx(0.6) and cur.weights[c].item() == 1.0
    assert cur.active[o]
    # Next iteration two resample steps each finish one success on o (now weight 0.6). Per call
    # o gets +0.2 (its own success) and +0.2 (its block): 0.6 → 1.0 after the first call, capped.
    # A neighbour n of o outside everything (weight 0) gets +0.2 per success: 0.4.
    n = next(x for x in grid.neighbours(o) if cur.weights[x] == 0)
    for _ in range(2):
        cur.record(torch.tensor([o]), torch.tensor([True]))
    cur.update()
    assert cur.weights[o].item() == 1.0
    assert cur.weights[n].item() == pytest.approx(0.4)


def wtw_reference(grid, weights, calls, increment=0.2):
    """WTW's update applied call by call, sequentially (the original's order of additions)."""
    w = weights.clone()
    for cells, success in calls:
        won = [c for c, s in zip(cells, success, strict=True) if s]
        for c in set(won):  # fancy-indexed assignment: once per distinct successful cell
            w[c] = min(w[c] + increment, 1.0)
        for c in won:  # then once per successful matchup, over its 3×3 block
            for x in [c, *grid.neighbours(c)]:
                w[x] = min(w[x] + increment, 1.0)
    return w


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 4))
def test_wtw_rule_matches_the_call_by_call_reference(seed, n_iterations):
    grid = default_grid()
    cur = GridCurriculum(grid, increment=0.2, rule="wtw", seed=seed, device="cpu")
    g = torch.Generator().manual_seed(seed)
    for _ in range(n_iterations):
        calls = []
        for _ in range(3):  # three resample steps per iteration
            cells, _ = cur.sample(6)
            success = torch.rand(6, generator=g) < 0.4
            mask = torch.rand(6, generator=g) < 0.8  # envs whose segment really ended
            cur.record(cells, success, mask)
            calls.append((cells[mask].tolist(), success[mask].tolist()))
        want = wtw_reference(grid, cur.weights, calls)
        cur.update()
        torch.testing.assert_close(cur.weights, want, rtol=0, atol=1e-12)
        assert torch.equal(cur.active, want > 0)
    p = cur.probabilities()
    assert p.sum().item() == pytest.approx(1.0)
    assert torch.allclose(p, cur.weights / cur.weights.sum())


def test_uniform_control(grid):
    cur = UniformCurriculum(grid, seed=0, device="cpu")
    assert cur.active.all()
    assert torch.allclose(cur.probabilities(), torch.full((144,), 1 / 144, dtype=torch.float64))
    idx, _ = cur.sample(1000)
    cur.record(idx, torch.ones(1000, dtype=torch.bool))
    cur.update()
    assert cur.active.all() and cur.summary()["mean_win_rate"].item() == 1.0
    assert cur.summary()["active_area"].item() == 36.0
    assert torch.isnan(cur.summary()["policy_rating"])


@pytest.mark.parametrize("name", VELOCITY_CURRICULA)
def test_common_api_shapes(name):
    cur = build_velocity_curriculum(compose([f"curriculum={name}"]), "cpu")
    idx, cmd = cur.sample(8)
    assert idx.shape == (8,) and idx.dtype == torch.long
    assert cmd.shape == (8, 3) and cmd.dtype == torch.float32
    assert cur.active[idx].all()
    cur.record(idx, torch.ones(8, dtype=torch.bool), mask=torch.arange(8) < 5)
    out = cur.update()
    assert out["matchups"].item() == 5
    s = cur.summary()
    for key in ("active_area", "policy_rating", "mean_win_rate", "max_vx"):
        assert s[key].ndim == 0
    assert s["max_vx"].item() == pytest.approx(cmd[:, 0].max().item())
    assert cur.probabilities().shape == (144,)
    snap = cur.snapshot()
    assert snap["probabilities"].shape == (12, 12) and snap["vx_counts_iteration"].sum().item() == 8
    assert snap["vx_counts_total"].sum().item() == 8
    assert cur.sample(0)[1].shape == (0, 3)
