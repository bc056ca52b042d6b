"""The paper's evaluation metrics (§IV-B, Eqs 13–15) as pure functions of recorded time series.

Series are (T, N) tensors: T control steps of N envs. ``valid`` (T, N) bool marks the samples
that count (inside the measurement window and before a fall); a metric over no valid sample is
NaN. ``dt`` is the control period (s).
"""

from __future__ import annotations

import math

import torch


def _count(valid: torch.Tensor) -> torch.Tensor:
    return valid.sum(0).to(torch.float64)


def masked_mean(x: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Mean over time of the valid samples, (N,); NaN where none is valid."""
    n = _count(valid)
    s = torch.where(valid, x, torch.zeros_like(x)).to(torch.float64).sum(0)
    return torch.where(n > 0, s / n.clamp(min=1), torch.full_like(s, math.nan))


def mean_power(power: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Eq 13 averaged over the window (W). ``power`` is the simulator's per-step P = Σ_i max(τ_i q̇_i, 0),
    evaluated at every physics substep and averaged over the control step (``Simulator.power``)."""
    return masked_mean(power, valid)


def energy(power: torch.Tensor, valid: torch.Tensor, dt: float) -> torch.Tensor:
    """∫ P dt (J) over the valid samples, the numerator of Eq 14."""
    return torch.where(valid, power, torch.zeros_like(power)).to(torch.float64).sum(0) * dt


def distance(v: torch.Tensor, valid: torch.Tensor, dt: float) -> torch.Tensor:
    """Signed distance (m) covered along one base-frame axis, Σ_t v_t dt over the valid samples.

    With v = v_x it is d of Eq 14: the forward distance the robot carried its load, which
    follows the path when the heading drifts and, unlike a path length, does not count the
    trot's sway or a standing robot's jitter as travel.
    """
    return torch.where(valid, v, torch.zeros_like(v)).to(torch.float64).sum(0) * dt


def cost_of_transport(
    energy_j: torch.Tensor, mass_kg: torch.Tensor, distance_m: torch.Tensor, gravity: float
) -> torch.Tensor:
    """Eq 14: CoT = ∫P dt / (m · g · d), dimensionless; +inf for energy spent without moving
    forward (d <= 0)."""
    e, m, d = (torch.as_tensor(x, dtype=torch.float64) for x in (energy_j, mass_kg, distance_m))
    denom = m * float(gravity) * d
    return torch.where(denom > 0, e / torch.where(denom > 0, denom, torch.ones_like(denom)), math.inf)


def rmse(cmd: torch.Tensor, measured: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Eq 15: sqrt(1/T Σ_t (v_x,t^cmd − v_x,t)²) over the valid samples, (N,)."""
    err2 = (cmd.to(torch.float64) - measured.to(torch.float64)) ** 2
    return masked_mean(err2, valid).sqrt()


def max_windowed_mean(
    x: torch.Tensor, valid: torch.Tensor, window: int, *, empty: float = 0.0
) -> torch.Tensor:
    """The largest mean of ``x`` over ``window`` consecutive samples that are all valid, (N,).

    The max forward velocity of Fig 5: a speed counts only if it is held for the whole window,
    so one stride's surge does not. ``empty`` where no full valid window exists.
    """
    T, n = x.shape
    if window > T:
        return torch.full((n,), float(empty), dtype=torch.float64, device=x.device)
    z = torch.zeros(1, n, dtype=torch.float64, device=x.device)
    xs = torch.cat([z, torch.where(valid, x, torch.zeros_like(x)).to(torch.float64).cumsum(0)])
    vs = torch.cat([z, valid.to(torch.float64).cumsum(0)])
    means = (xs[window:] - xs[:-window]) / window  # (T − window + 1, N): window ending at t
    full = (vs[window:] - vs[:-window]) == window
    best = torch.where(full, means, torch.full_like(means, -math.inf)).amax(0)
    return torch.where(torch.isfinite(best), best, torch.full_like(best, float(empty)))


def before(step: torch.Tensor, T: int) -> torch.Tensor:
    """(T, N) bool: sample t comes before ``step`` (N,), e.g. before each env's fall."""
    return torch.arange(T, device=step.device)[:, None] < step[None, :]
