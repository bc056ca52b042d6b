"""Capacity trials: the torque-limit rule (ahc.eval.evaluator.TorqueWatch), the failure modes
(ahc.eval.failures) and the 50 % failure payload with its bootstrap (ahc.eval.capacity)."""

import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import torch

from ahc.eval import capacity, failures
from ahc.eval.evaluator import TorqueWatch

LIMITS = [23.7, 23.7, 45.43] * 4


class FakeSim:
    """What TorqueWatch reads of a simulator: torques, joint speeds and the actuator's bounds."""

    def __init__(self, n=3):
        self.num_envs, self.device = n, torch.device("cpu")
        self.robot = SimpleNamespace(torque_limits=np.array(LIMITS))
        self.torque = torch.zeros(n, 12)
        self.qvel = torch.zeros(n, 18)

    def torque_bounds(self, dof_vel):
        hi = torch.tensor(LIMITS).expand_as(dof_vel)
        return -hi, hi


class SpeedEnvelope(FakeSim):
    """A DC-motor-like envelope: the upper bound falls with the joint speed."""

    def torque_bounds(self, dof_vel):
        lo, hi = super().torque_bounds(dof_vel)
        return lo, hi * (1 - dof_vel / 30.0).clamp(0, 1)


def watch_steps(sim, pattern, *, window=10, max_fraction=0.5, tolerance=0.02, alive=None):
    """Step a TorqueWatch through ``pattern`` (T, n) of bools: env i's joints at the torque
    limits where True, at 10 % of them where False."""
    T = len(pattern)
    w = TorqueWatch(sim, T, window, max_fraction, tolerance)
    limits = torch.tensor(LIMITS).expand(sim.num_envs, 12)
    for t, row in enumerate(pattern):
        sim.torque = torch.where(torch.tensor(row)[:, None], limits, 0.1 * limits)
        w.update(t, torch.ones(sim.num_envs, dtype=torch.bool) if alive is None else alive(t))
    return w


def test_a_joint_trips_the_rule_after_more_than_max_fraction_of_a_window_at_its_limit():
    # Env 0: at its limit from step 5 on; env 1: every other step (half of any window, never
    # more); env 2: 6 steps at the limit, then free.
    T = 30
    pattern = [[t >= 5, t % 2 == 0, 3 <= t < 9] for t in range(T)]
    w = watch_steps(FakeSim(), pattern)
    # Env 0 has 6 of the last 10 steps at the limit at step 10 (steps 5-10): 0.6 > 0.5.
    assert w.at.tolist() == [10, T, 8]
    assert w.frac.tolist() == pytest.approx([1.0, 0.5, 0.6])


def test_the_rule_counts_only_before_a_fall_and_within_the_tolerance():
    pattern = [[True, True, True] for _ in range(20)]
    # Env 1 fell at step 3: nothing after it counts.
    w = watch_steps(FakeSim(), pattern, alive=lambda t: torch.tensor([True, t < 3, True]))
    assert w.at[0] == 5 and w.at[1] == 20 and w.frac[1] == pytest.approx(0.3)

    class Near(FakeSim):  # torques 1 % below the bound: inside a 2 % tolerance, not 0.5 %
        def torque_bounds(self, dof_vel):
            lo, hi = super().torque_bounds(dof_vel)
            return lo, hi * 1.01

    assert watch_steps(Near(), pattern, tolerance=0.02).at[0] == 5
    assert watch_steps(Near(), pattern, tolerance=0.005).at[0] == 20


def test_an_envelope_that_narrows_with_speed_is_judged_at_its_own_bounds():
    sim = SpeedEnvelope(n=2)
    sim.qvel[:, 6:] = torch.tensor([[15.0], [0.0]])  # env 0 at half the speed limit
    # Both apply 12 N·m on the hips (half of 23.7): env 0 is at its envelope, env 1 is not.
    w = TorqueWatch(sim, 20, 10, 0.5, 0.02)
    for t in range(20):
        sim.torque = torch.zeros(2, 12)
        sim.torque[:, 0] = 23.7 * 0.5
        w.update(t, torch.ones(2, dtype=torch.bool))
    assert w.at.tolist() == [5, 20]


def test_failure_modes_take_the_first_that_applies():
    data = {
        "trial": [0, 1, 2, 3, 4],
        "max_speed": [1.0, 1.0, 0.1, 0.1, 0.0],
        "fell": [0, 1, 0, 1, 1],
        "torque_limited": [0, 0, 0, 0, 1],
    }
    modes = failures.modes("max_speed", data, 0.2)
    assert modes.tolist() == ["none", "fall", "slow", "fall", "torque_limit"]
    assert failures.modes("max_speed", data, 0.05).tolist()[2] == "none"
    assert failures.counts(modes, "max_speed") == {"none": 1, "torque_limit": 1, "fall": 2, "slow": 1}


def test_old_csvs_have_no_torque_rule_and_course_failures_without_a_mode():
    old_speed = pd.DataFrame({"payload_kg": [0, 0], "trial": [0, 1], "max_speed": [1.0, 1.0], "fell": [0, 1]})
    assert failures.modes("max_speed", old_speed, 0.2).tolist() == ["none", "fall"]
    old_course = pd.DataFrame(
        {"payload_kg": [13, 13], "trial": [0, 1], "mean_speed": [1, 0.2], "failed": [0, 1]}
    )
    modes = failures.modes("max_payload", old_course, 0.2)
    assert modes.tolist() == ["none", "unrecorded"]
    assert failures.counts(modes, "max_payload")["unrecorded"] == 1
    new_course = old_course.assign(failure=["none", "lateral_drift"], torque_limited=[0, 0])
    assert failures.modes("max_payload", new_course, 0.2).tolist() == ["none", "lateral_drift"]
    assert "unrecorded" not in failures.counts(failures.modes("max_payload", new_course, 0.2), "max_payload")


def trials(p50, scale, grid=range(0, 61), n=100, seed=1):
    """Failures drawn from a logistic curve with its 50 % at ``p50`` kg."""
    x = np.repeat(np.asarray(grid, dtype=float), n)
    y = np.random.default_rng(seed).random(len(x)) < 1 / (1 + np.exp(-(x - p50) / scale))
    return x, y


BOOT = {"resamples": 500, "level": 0.95, "seed": 0}


def test_the_fit_is_the_maximum_likelihood_and_its_interval_covers_the_truth():
    x, y = trials(33.3, 1.5)
    f = capacity.fifty(x, y, **BOOT)
    assert f.status == "fit" and f.lo < 33.3 < f.hi and f.hi - f.lo < 1.5
    # A coarse search of the likelihood finds the same maximum.
    grid = np.arange(61.0)
    k = np.array([y[x == g].sum() for g in grid])
    best = max(
        ((k * (a + b * grid) - 100 * np.logaddexp(0, a + b * grid)).sum(), -a / b)
        for a in np.linspace(-40, -10, 121)
        for b in np.linspace(0.3, 1.2, 91)
    )
    assert f.kg == pytest.approx(best[1], abs=0.1)
    # Seeded: the same trials give the same interval; another seed another one.
    assert capacity.fifty(x, y, **BOOT) == f
    assert capacity.fifty(x, y, **{**BOOT, "seed": 1}).lo != f.lo


def test_no_failure_is_above_the_grid_and_all_failures_below():
    x = np.repeat(np.arange(0, 31.0), 10)
    above = capacity.fifty(x, np.zeros(len(x), bool), **BOOT)
    assert (above.status, above.lo, above.hi) == ("above", 30.0, math.inf) and math.isnan(above.kg)
    below = capacity.fifty(x, np.ones(len(x), bool), **BOOT)
    assert (below.status, below.lo, below.hi) == ("below", -math.inf, 0.0)
    assert above.as_json()["hi"] is None and above.as_json()["grid_kg"] == [0.0, 30.0]


def test_separated_trials_give_the_gap_not_a_slope():
    x = np.repeat(np.arange(0, 61.0), 20)
    f = capacity.fifty(x, x > 33.5, **BOOT)  # all carried to 33 kg, all failed from 34
    assert (f.status, f.kg, f.lo, f.hi) == ("separated", 33.5, 33.0, 34.0)
    # 8 of 20 failing at 33 kg only: the limit of the fit is 33 kg, between 32 and 34.
    mixed = (x > 33) | ((x == 33) & (np.tile(np.arange(20), 61) < 8))
    f = capacity.fifty(x, mixed, **BOOT)
    assert (f.status, f.kg, f.lo, f.hi) == ("separated", 33.0, 32.0, 34.0)


def test_failures_that_do_not_grow_with_the_payload_have_no_estimate():
    x = np.repeat(np.arange(0, 21.0), 10)
    f = capacity.fifty(x, x < 5, **BOOT)
    assert f.status == "not_increasing" and math.isnan(f.kg) and f.undefined == BOOT["resamples"]


def test_a_run_capacity_names_the_modes_at_the_payload_that_ended_it():
    x = np.repeat(np.arange(0, 6.0), 4)
    mode = np.where(x >= 4, "fall", "none").astype(object)
    mode[(x == 3) & (np.arange(len(x)) % 4 == 0)] = "slow"  # one slow trial of four at 3 kg
    mode[(x == 4) & (np.arange(len(x)) % 4 == 0)] = "torque_limit"
    data = {
        "payload_kg": x,
        "trial": np.tile(np.arange(4), 6),
        "max_speed": np.where(mode == "slow", 0.1, 1.0),
        "fell": (mode == "fall").astype(int),
        "torque_limited": (mode == "torque_limit").astype(int),
    }
    c = capacity.run_capacity("max_speed", data, moving_speed=0.2, failure_fraction=0.5, boot=BOOT)
    assert c["kg"] == 3.0 and c["first_failed_kg"] == 4.0 and not c["lower_bound"]
    assert c["failure_modes_at_first_failed"] == {"none": 0, "torque_limit": 1, "fall": 3, "slow": 0}
    assert c["failure_modes"] == {"none": 15, "torque_limit": 1, "fall": 7, "slow": 1}
    assert 3.0 <= c["fifty"].kg <= 4.0
