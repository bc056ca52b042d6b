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
    decide,
    energy_reward,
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
    on, off = build_gate(compose(["gate=on"]), 1, "cpu"), build_gate(compose(["gate=off"]), 1, "cpu")
    wasteful = signals([[0.95, 0.95, 0.01]])
    for g in (on, off):
        g.accumulate(wasteful)
    assert on.finish(torch.tensor([True]))[0].item() is False
    assert off.finish(torch.tensor([True]))[0].item() is True
