"""Eqs 13-15 and the windowed max speed against hand computations (ahc.eval.metrics)."""

import math

import pytest
import torch

from ahc.eval import metrics

DT = 0.02


def col(*values):
    """A (T, 1) series."""
    return torch.tensor(values, dtype=torch.float32)[:, None]


def test_mean_power_and_energy_over_the_valid_samples_only():
    power = col(10.0, 20.0, 30.0, 1000.0)
    valid = torch.tensor([True, True, True, False])[:, None]
    assert metrics.mean_power(power, valid).item() == pytest.approx(20.0)
    # ∫P dt = (10 + 20 + 30) W × 0.02 s = 1.2 J
    assert metrics.energy(power, valid, DT).item() == pytest.approx(1.2)


def test_cost_of_transport_by_hand():
    # 500 J to carry 20 kg (15 + 5) over 10 m: 500 / (20 · 9.81 · 10) = 0.25484…
    cot = metrics.cost_of_transport(torch.tensor([500.0]), torch.tensor([20.0]), torch.tensor([10.0]), 9.81)
    assert cot.item() == pytest.approx(500.0 / (20.0 * 9.81 * 10.0))
    # Energy spent without moving forward has no finite cost of transport.
    still = metrics.cost_of_transport(
        torch.tensor([5.0, 5.0]), torch.tensor([15.0, 15.0]), torch.tensor([0.0, -1.0]), 9.81
    )
    assert still.tolist() == [math.inf, math.inf]


def test_forward_distance_is_the_signed_integral_of_velocity():
    vx = col(1.0, 1.0, -0.5, 2.0)
    valid = torch.tensor([True, True, True, False])[:, None]
    assert metrics.distance(vx, valid, DT).item() == pytest.approx((1.0 + 1.0 - 0.5) * DT)
    # A standing robot's jitter travels nowhere.
    jitter = col(0.1, -0.1, 0.1, -0.1)
    assert metrics.distance(jitter, torch.ones(4, 1, dtype=torch.bool), DT).item() == pytest.approx(
        0.0, abs=1e-9
    )


def test_rmse_eq15_by_hand():
    cmd = col(1.0, 1.0, 1.0, 1.0)
    v = col(0.0, 0.5, 1.0, 9.0)
    valid = torch.tensor([True, True, True, False])[:, None]
    # sqrt((1² + 0.5² + 0²) / 3)
    assert metrics.rmse(cmd, v, valid).item() == pytest.approx(math.sqrt(1.25 / 3))
    # A robot that stands still under a command c has RMSE |c|.
    assert metrics.rmse(
        col(2.0, 2.0), col(0.0, 0.0), torch.ones(2, 1, dtype=torch.bool)
    ).item() == pytest.approx(2.0)


def test_no_valid_sample_gives_nan():
    none = torch.zeros(3, 1, dtype=torch.bool)
    assert math.isnan(metrics.rmse(col(1.0, 1.0, 1.0), col(0.0, 0.0, 0.0), none).item())
    assert math.isnan(metrics.mean_power(col(1.0, 1.0, 1.0), none).item())


def test_max_windowed_mean_by_hand():
    v = col(0.0, 1.0, 3.0, 2.0, 0.0)
    valid = torch.ones(5, 1, dtype=torch.bool)
    # Windows of 2: 0.5, 2.0, 2.5, 1.0 → 2.5; one sample's peak (3.0) does not count.
    assert metrics.max_windowed_mean(v, valid, 2).item() == pytest.approx(2.5)
    # A fall after step 2: only the windows inside steps 0-2 count (0.5, 2.0).
    alive = metrics.before(torch.tensor([3]), 5)
    assert metrics.max_windowed_mean(v, alive, 2).item() == pytest.approx(2.0)
    # No full window before the fall: 0.
    assert metrics.max_windowed_mean(v, metrics.before(torch.tensor([1]), 5), 2).item() == 0.0
    # Per env, independently.
    two = torch.tensor([[1.0, 4.0], [1.0, 4.0], [5.0, 0.0]])
    got = metrics.max_windowed_mean(two, torch.ones(3, 2, dtype=torch.bool), 2)
    assert got.tolist() == pytest.approx([3.0, 4.0])


def test_before_marks_the_samples_before_each_fall():
    assert metrics.before(torch.tensor([1, 3]), 3).tolist() == [[True, True], [False, True], [False, True]]
