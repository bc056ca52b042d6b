"""The success gate (Eqs 11–12): reward functions, truth table and the segment accumulator."""

import itertools
import math

import pytest
import torch

from ahc.config import compose
from ahc.curriculum.factory import build_gate
from ahc.curriculum.gate import (
    SIGNALS,
    GateParams,
    SuccessGate,
    band_index,
    decide,
    energy_reward,
    energy_statistic,
    histogram_quantile,
    positive_power,
    tracking_reward,
)


def signals(rows) -> torch.Tensor:
    """(n, len(SIGNALS)): the Eq 11–12 columns given, the others zero."""
    r = torch.tensor(rows, dtype=torch.float64)
    return torch.cat([r, torch.zeros(r.shape[0], len(SIGNALS) - r.shape[1], dtype=torch.float64)], dim=1)


PARAMS = dict(
    sigma_x=1.0,
    sigma_z=1.0,
    gamma_v=0.8,
    gamma_w=0.7,
    gamma_en=0.35,
    lambda_x=1.0,
    lambda_z=1.0,
    epsilon=0.1,
    gravity=9.81,
)


def test_eq11_by_hand():
    # exp(−|1.2 − 1.5| / 1) = e^−0.3 = 0.7408182
    assert tracking_reward(torch.tensor(1.2), torch.tensor(1.5), 1.0).item() == pytest.approx(0.7408182207)
    assert tracking_reward(torch.tensor(-0.5), torch.tensor(0.5), 2.0).item() == pytest.approx(math.exp(-0.5))


def test_eq12_by_hand():
    # 150 W, 15 + 5 kg, |v_x| 1.2, |ω_z| 0.4, λ = 1, ε = 0.1, g = 9.81:
    # exp(−150 / (20 · 1.7 · 9.81)) = exp(−0.449735) = 0.6378060
    r = energy_reward(
        torch.tensor(150.0),
        20.0,
        torch.tensor(-1.2),
        torch.tensor(0.4),
        lambda_x=1.0,
        lambda_z=1.0,
        epsilon=0.1,
        gravity=9.81,
    )
    assert r.item() == pytest.approx(0.6378059644, rel=1e-6)
    # Standing still stays finite thanks to ε.
    still = energy_reward(
        torch.tensor(30.0),
        15.0,
        torch.tensor(0.0),
        torch.tensor(0.0),
        lambda_x=1.0,
        lambda_z=1.0,
        epsilon=0.1,
        gravity=9.81,
    )
    assert still.item() == pytest.approx(math.exp(-30 / (15 * 0.1 * 9.81)))


def test_positive_power_counts_only_positive_work():
    tau = torch.tensor([[2.0, -3.0, 1.0]])
    qd = torch.tensor([[1.0, 2.0, -4.0]])
    assert positive_power(tau, qd).tolist() == [2.0]


@pytest.mark.parametrize("in_success", [True, False])
def test_truth_table(in_success):
    p = GateParams(in_success=in_success, **PARAMS)
    rows = list(itertools.product([False, True], repeat=4))  # vx ok, wz ok, en ok, fell
    means = torch.tensor(
        [[0.9 if a else 0.5, 0.8 if b else 0.6, 0.5 if c else 0.2] for a, b, c, _ in rows],
        dtype=torch.float64,
    )
    fell = torch.tensor([d for *_, d in rows])
    got = decide(means, fell, p).tolist()
    want = [a and b and (c or not in_success) and not d for a, b, c, d in rows]
    assert got == want


def test_thresholds_are_inclusive():
    p = GateParams(in_success=True, **PARAMS)
    at = torch.tensor([[0.8, 0.7, 0.35]], dtype=torch.float64)
    assert decide(at, torch.tensor([False]), p).item() is True


def test_accumulator_means_finish_and_reset():
    gate = SuccessGate(GateParams(in_success=True, **PARAMS), num_envs=3)
    good = signals([[0.9, 0.9, 0.5]] * 3)
    bad = signals([[0.5, 0.9, 0.5]] * 3)
    gate.accumulate(good)
    gate.accumulate(good)
    gate.accumulate(bad)  # env means: r_vx = (0.9 + 0.9 + 0.5)/3 = 0.7667 < 0.8 → loss
    success, means = gate.finish(torch.tensor([True, False, False]))
    assert success.tolist() == [False, False, False]
    assert means[0, :3].tolist() == pytest.approx([2.3 / 3, 0.9, 0.5])
    assert gate.steps.tolist() == [0, 3, 3]
    for _ in range(3):
        gate.accumulate(good)
    # env 0: three good steps → win; env 1: 3 good + 3 good minus one bad → (5·0.9 + 0.5)/6 = 0.833 → win;
    # env 2 ended by a fall → loss whatever its means.
    success, means = gate.finish(torch.tensor([True, True, True]), fell=torch.tensor([False, False, True]))
    assert success.tolist() == [True, True, False]
    assert means[1, 0].item() == pytest.approx((5 * 0.9 + 0.5) / 6)
    assert gate.steps.tolist() == [0, 0, 0] and gate.sums.abs().sum().item() == 0


def test_segment_without_steps_is_a_loss():
    gate = SuccessGate(GateParams(in_success=False, **PARAMS), num_envs=2)
    success, means = gate.finish(torch.tensor([True, True]))
    assert success.tolist() == [False, False] and torch.isnan(means).all()


def test_step_computes_rewards_and_checks_shapes():
    gate = build_gate(compose(), num_envs=2, device="cpu")
    r = gate.step(
        vx=torch.tensor([1.0, 0.0]), wz=torch.tensor([0.0, 0.0]), vx_cmd=torch.tensor([1.0, 2.0]),
        wz_cmd=torch.tensor([0.0, 0.0]), power=torch.tensor([10.0, 10.0]), total_mass=torch.tensor([16.0, 16.0]),
    )  # fmt: skip
    assert r.shape == (2, 3) and r[0, 0].item() == 1.0 and r[1, 0].item() == pytest.approx(math.exp(-2.0))
    with pytest.raises(ValueError, match="expected"):
        gate.accumulate(torch.zeros(3, len(SIGNALS)))
    # The step's signals: Eqs 11–12, then power and the measured |v_x|, |ω_z| Eq 12 divides by.
    assert gate.sums[:, 3:6].tolist() == [[10.0, 1.0, 0.0], [10.0, 0.0, 0.0]]


def test_gate_off_ignores_energy():
    fixed = "gate.threshold=fixed"
    on, off = (build_gate(compose([f"gate={g}", fixed]), 1, "cpu") for g in ("on", "off"))
    # 500 W at 1 m/s for 16 kg: Eq 12 of the segment's means is e^-2.2, far below γ_en.
    wasteful = signals([[0.95, 0.95, 0.01, 500.0, 1.0, 0.0]])
    for g in (on, off):
        g.accumulate(wasteful)
    assert on.finish(torch.tensor([True]), total_mass=16.0)[0].item() is False
    assert off.finish(torch.tensor([True]), total_mass=16.0)[0].item() is True


def test_segment_statistic_is_eq12_of_the_segment_means():
    p = GateParams(in_success=True, **{**PARAMS, "gamma_en": 0.5}, statistic="segment")
    # Two steps: 100 W at 1 m/s, 300 W at 2 m/s, 20 kg: Eq 12 of the means (200 W, 1.5 m/s),
    # not the mean of the two steps' r_en.
    steps = signals([[0.9, 0.9, 0.0, 100.0, 1.0, 0.0], [0.9, 0.9, 0.0, 300.0, 2.0, 0.0]])
    means = steps.mean(0, keepdim=True)
    want = math.exp(-200.0 / (20.0 * (1.5 + 0.1) * 9.81))
    assert energy_statistic(means, p, 20.0).item() == pytest.approx(want)
    with pytest.raises(ValueError, match="total mass"):
        energy_statistic(means, p)
    step_mean = GateParams(in_success=True, **PARAMS)
    assert energy_statistic(means, step_mean).item() == 0.0  # the R_EN column


def test_each_speed_band_has_its_threshold():
    bands = (0.0, 1.0, 2.0)
    p = GateParams(in_success=True, **{**PARAMS, "gamma_en": (0.2, 0.5, 0.8)}, bands=bands)
    # r̄_en 0.6 at |v_x| 0.5, 1.5 and 2.5 m/s: passes the first two bands' thresholds only.
    means = signals([[0.9, 0.9, 0.6, 0.0, v, 0.0] for v in (0.5, 1.5, 2.5, 1.0)])
    assert decide(means, torch.zeros(4, dtype=torch.bool), p).tolist() == [True, True, False, True]
    assert band_index(torch.tensor([0.0, 0.99, 1.0, 7.0, math.nan]), torch.tensor(bands)).tolist() == [
        0, 0, 1, 2, 2,
    ]  # fmt: skip
    with pytest.raises(ValueError, match="3 |v_x| bands"):
        GateParams(in_success=True, **{**PARAMS, "gamma_en": (0.2, 0.5)}, bands=bands)


def test_histogram_quantile_matches_the_sample_quantile():
    g = torch.Generator().manual_seed(0)
    x = 0.55 + 0.2 * torch.rand(5000, generator=g, dtype=torch.float64)
    bins = 1000
    hist = torch.zeros(2, bins, dtype=torch.float64)
    hist[0].index_add_(0, (x * bins).long(), torch.ones_like(x))
    for q in (0.1, 0.5):
        got = histogram_quantile(hist, q, min_mass=50)
        assert abs(float(got[0]) - float(torch.quantile(x, q))) < 1.5 / bins
        assert float(got[1]) == 0.0  # an empty row: no threshold


def _follow_gate(share=0.2, min_segments=50, segments=400, n=64):
    p = GateParams(
        in_success=True,
        **{**PARAMS, "gamma_en": 0.5},
        statistic="step_mean",
        bands=(0.0, 1.0),
        threshold="follow",
        reject_share=share,
        follow_segments=segments,
        follow_min_segments=min_segments,
    )
    return SuccessGate(p, num_envs=n)


def _play(gate, g, level, n=64):
    """One iteration: every env finishes a tracked segment, half slow, half fast, r̄_en uniform
    in [level, level + 0.2] (fast ones 0.1 lower); returns the verdicts."""
    vx = torch.where(torch.arange(n) % 2 == 0, 0.5, 1.5).double()
    r_en = level + 0.2 * torch.rand(n, generator=g, dtype=torch.float64) - 0.1 * (vx > 1)
    gate.accumulate(
        signals([[0.95, 0.95, float(r), 0.0, float(v), 0.0] for r, v in zip(r_en, vx, strict=True)])
    )
    success, _ = gate.finish(torch.ones(n, dtype=torch.bool))
    gate.reduce_()
    gate.update()
    return success, vx


def test_follow_rejects_its_share_of_each_band_and_follows_the_policy():
    gate, g = _follow_gate(), torch.Generator().manual_seed(1)
    success, _ = _play(gate, g, 0.3)
    assert success.all(), "nothing is rejected before a band holds its minimum of segments"
    rejected = {0.3: [], 0.7: []}
    for level in (0.3, 0.7):  # the policy gets more efficient halfway
        for i in range(60):
            success, vx = _play(gate, g, level)
            # The memory (~400 per band at 32 a step: an e-folding of 12.5 iterations) has
            # forgotten the old policy after 40.
            if i >= 40:
                rejected[level] += [(~success[vx < 1]).double().mean(), (~success[vx > 1]).double().mean()]
    for level, shares in rejected.items():
        assert abs(float(torch.stack(shares).mean()) - 0.2) < 0.04, (level, shares)
    # Each band's γ_en sits at the 0.2 quantile of its own distribution: U(0.7, 0.9) slow,
    # U(0.6, 0.8) fast.
    assert gate.thresholds.tolist() == pytest.approx([0.74, 0.64], abs=0.02)
    assert gate.status()["gate_rejected_share"] == pytest.approx(0.2, abs=0.15)


def test_follow_state_roundtrips_and_is_what_ranks_share():
    gate, g = _follow_gate(), torch.Generator().manual_seed(2)
    for _ in range(5):
        _play(gate, g, 0.5)
    other = _follow_gate()
    fp = other.fingerprint()
    other.load_state_dict(gate.state_dict())
    assert torch.equal(other.thresholds, gate.thresholds) and torch.equal(other.histogram, gate.histogram)
    assert not torch.equal(other.fingerprint(), fp) and torch.equal(other.fingerprint(), gate.fingerprint())
    # Another number of envs (a resume with another number of ranks): only the shared part.
    wider = _follow_gate(n=8)
    wider.load_shared_state_dict(gate.state_dict())
    assert torch.equal(wider.thresholds, gate.thresholds)
    # A gate state from before the thresholds were state (sums and steps only) loads.
    old = _follow_gate()
    old.load_state_dict({"sums": gate.sums, "steps": gate.steps})
    assert old.thresholds.tolist() == [0.0, 0.0]


def test_fixed_thresholds_stay_put():
    cfg = compose(["gate.threshold=fixed"])
    gate = build_gate(cfg, num_envs=4, device="cpu")
    before = gate.thresholds.clone()
    gate.accumulate(signals([[0.95, 0.95, 0.5, 100.0, 1.0, 0.0]] * 4))
    gate.finish(torch.ones(4, dtype=torch.bool), total_mass=20.0)
    gate.update()
    assert torch.equal(gate.thresholds, before)
    assert before.tolist() == list(cfg.gate.gamma_en)
    assert gate.status()["gate_tracked"] == 4.0


def test_on_a_policy_far_less_efficient_than_the_calibration_the_follow_gate_holds_its_share():
    """Issue 34's quick-preset case: a policy whose segments all fall below the thresholds
    calibrated on a trained ungated one. The fixed gate rejects nearly all its tracked
    segments, the following one its share of each band."""
    g = torch.Generator().manual_seed(3)
    gates = {
        rule: build_gate(compose(["experiment=quick", f"gate.threshold={rule}"]), 48, "cpu")
        for rule in ("follow", "fixed")
    }
    share = float(compose(["experiment=quick"]).gate.reject_share)
    vx = torch.tensor([0.25, 0.75, 1.25] * 16, dtype=torch.float64)
    rejected = {rule: [] for rule in gates}
    for i in range(60):
        # P/(m g) ≈ 0.6 + 0.5 |v_x|: twice the study's AHC w/o at a walk (statistic ~0.4-0.5).
        power = 20 * 9.81 * (0.6 + 0.5 * vx) * (0.8 + 0.4 * torch.rand(48, generator=g, dtype=torch.float64))
        rows = [[0.95, 0.95, 0.4, float(p), float(v), 0.0] for p, v in zip(power, vx, strict=True)]
        for rule, gate in gates.items():
            gate.accumulate(signals(rows))
            success, _ = gate.finish(torch.ones(48, dtype=torch.bool), total_mass=20.0)
            gate.update()
            if i >= 30:
                rejected[rule].append(
                    [float((~success[vx == v]).double().mean()) for v in (0.25, 0.75, 1.25)]
                )
    fixed, follow = torch.tensor(rejected["fixed"]).mean(0), torch.tensor(rejected["follow"]).mean(0)
    assert (fixed > 0.9).all(), fixed
    assert ((follow - share).abs() < 0.04).all(), follow
