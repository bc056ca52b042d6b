"""A run's payload capacity from its capacity trials, one definition for `ahc eval` (eval.json)
and `ahc report` (the CSVs): the heaviest payload carried before the first failure, and the 50 %
failure payload of a logistic fit with a bootstrap interval (docs/design.md §9, "Capacities")."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ahc.eval import failures

# Newton's method on the log-likelihood: it converges in ~10 steps where a maximum exists.
NEWTON_STEPS = 100
NEWTON_TOL = 1e-10


@dataclass(frozen=True)
class Fifty:
    """The payload (kg) at which half the trials fail, and its bootstrap interval."""

    status: str  # fit, separated, above, below, not_increasing
    kg: float  # nan unless fit or separated
    lo: float  # interval bounds (kg); -inf / +inf: open beyond the grid; nan: none
    hi: float
    level: float
    resamples: int
    undefined: int  # resamples without an estimate (left out of the interval)
    grid: tuple[float, float]  # the lightest and heaviest payload tested

    def as_json(self) -> dict:
        """For eval.json: infinite bounds as null (open beyond the grid: see ``grid_kg``)."""
        d = asdict(self)
        grid = d.pop("grid")
        for k in ("kg", "lo", "hi"):
            d[k] = d[k] if math.isfinite(d[k]) else None
        return {**d, "grid_kg": list(grid)}


def _grouped(payload, failed) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Payloads (P,), failures (P,) and trials (P,) per payload, sorted by payload."""
    x, inv = np.unique(np.asarray(payload, dtype=float), return_inverse=True)
    k = np.bincount(inv, weights=np.asarray(failed, dtype=float), minlength=len(x))
    n = np.bincount(inv, minlength=len(x)).astype(float)
    return x, k, n


def _newton(z: np.ndarray, k: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Maximum-likelihood (a, b) of σ(a + b z) for B data sets at once: z (P,), k (B, P)
    failures of n (P,) trials. Assumes a maximum exists (no separation, 0 < Σk < Σn)."""
    rate = k.sum(1) / n.sum()
    a, b = np.log(rate / (1 - rate)), np.zeros(len(k))

    def loglik(a, b):
        eta = a[:, None] + b[:, None] * z
        # k·η − n·log(1 + e^η), stably.
        return (k * eta - n * np.logaddexp(0.0, eta)).sum(1)

    ll = loglik(a, b)
    for _ in range(NEWTON_STEPS):
        p = 0.5 * (1.0 + np.tanh(0.5 * (a[:, None] + b[:, None] * z)))  # σ(η), no overflow
        r, w = k - n * p, n * p * (1 - p)
        g0, g1 = r.sum(1), (r * z).sum(1)
        h00, h01, h11 = w.sum(1), (w * z).sum(1), (w * z * z).sum(1)
        det = h00 * h11 - h01 * h01
        det = np.where(det > 0, det, np.inf)  # a flat likelihood: no step
        da, db = (h11 * g0 - h01 * g1) / det, (h00 * g1 - h01 * g0) / det
        step = np.ones_like(a)
        for _ in range(30):  # halve a step that lowers the likelihood (concave: one exists)
            new = loglik(a + step * da, b + step * db)
            worse = new < ll - 1e-12
            if not worse.any():
                break
            step = np.where(worse, step / 2, step)
        a, b, ll = a + step * da, b + step * db, loglik(a + step * da, b + step * db)
        if np.all(np.abs(step * da) + np.abs(step * db) < NEWTON_TOL):
            break
    return a, b


def _estimates(x: np.ndarray, k: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 50 % payload of B data sets, k (B, P) failures of n (P,) trials at payloads x (P,):
    (kg, status), kg ±inf for above / below, nan for not_increasing."""
    B = len(k)
    kg, status = np.full(B, np.nan), np.full(B, "fit", dtype=object)
    fails, carries = k > 0, (n - k) > 0
    none, every = ~fails.any(1), ~carries.any(1)
    kg[none], status[none] = np.inf, "above"
    kg[every], status[every] = -np.inf, "below"
    mixed = ~none & ~every
    # Heaviest payload with a carried trial, lightest with a failed one.
    c_max = np.where(carries, x, -np.inf).max(1)
    f_min = np.where(fails, x, np.inf).min(1)
    sep = mixed & (c_max <= f_min)
    kg[sep], status[sep] = ((c_max + f_min) / 2)[sep], "separated"
    # Failure falling with payload, separably: the other direction's separation.
    rev = mixed & ~sep & (np.where(fails, x, -np.inf).max(1) <= np.where(carries, x, np.inf).min(1))
    status[rev] = "not_increasing"
    todo = mixed & ~sep & ~rev
    if todo.any():
        m, s = x.mean(), x.std() or 1.0
        z = (x - m) / s
        a, b = _newton(z, k[todo], n)
        ok = b > 0
        est = np.where(ok, m + s * (-a / np.where(ok, b, 1.0)), np.nan)
        kg[todo] = est
        status[np.flatnonzero(todo)[~ok]] = "not_increasing"
    return kg, status


def fifty(payload, failed, *, resamples: int, level: float, seed: int) -> Fifty:
    """The 50 % failure payload of trials (``payload``, ``failed``: one entry per trial); its
    statuses and interval are docs/design.md §9's."""
    x, k, n = _grouped(payload, failed)
    kg, status = (v[0] for v in _estimates(x, k[None], n))
    # Resampling the trials of a payload with replacement: a payload whose trials all failed
    # (or all carried) resamples to itself; the others draw n trials of which each is one of
    # the k failed ones with probability k/n.
    rng = np.random.default_rng(seed)
    boot = np.tile(k, (resamples, 1))
    for j in np.flatnonzero((k > 0) & (k < n)):
        boot[:, j] = (rng.integers(0, int(n[j]), size=(resamples, int(n[j]))) < k[j]).sum(1)
    est, _ = _estimates(x, boot, n)
    defined = est[~np.isnan(est)]
    alpha = 1.0 - level
    if len(defined):
        lo = float(np.quantile(defined, alpha / 2, method="inverted_cdf"))
        hi = float(np.quantile(defined, 1 - alpha / 2, method="inverted_cdf"))
    else:
        lo = hi = math.nan
    if status == "above":
        lo = float(x[-1])  # P50 > the heaviest payload tested
    elif status == "below":
        hi = float(x[0])
    elif status == "separated":
        # Every resample of separated trials is separated alike, so the bootstrap cannot see
        # where in the gap the 50 % lies: the interval is at least the gap between the heaviest
        # payload with no failure and the lightest with no carry (open where there is none).
        lo = min(lo, float(x[k == 0].max()) if (k == 0).any() else -math.inf)
        hi = max(hi, float(x[k == n].min()) if (k == n).any() else math.inf)
    point = float(kg) if status in ("fit", "separated") else math.nan
    grid = (float(x[0]), float(x[-1]))
    return Fifty(str(status), point, lo, hi, float(level), int(resamples), int(len(est) - len(defined)), grid)


def heaviest_before_failure(conditions) -> float | None:
    """The capacity rule of both `ahc eval` and `ahc report`: over ``(payload_kg, failed)``
    pairs, the heaviest payload before the first failed one going up from the lightest (None
    when the lightest fails): a policy that carries 19 kg but not 18 kg has a capacity of 17 kg."""
    best = None
    for p, failed in sorted(conditions):
        if failed:
            break
        best = float(p)
    return best


def heaviest(payload, failed, failure_fraction: float) -> float | None:
    """The heaviest payload that it and every lighter one failed in at most
    ``failure_fraction`` of their trials (None when the lightest already failed)."""
    x, k, n = _grouped(payload, failed)
    return heaviest_before_failure(zip(x.tolist(), (k / n > failure_fraction).tolist(), strict=True))


def run_capacity(protocol: str, data, *, moving_speed: float, failure_fraction: float, boot: dict) -> dict:
    """One run's capacity under ``protocol`` from its trials ``data`` (CSV columns by name):
    the heaviest payload before failure, the 50 % payload, and the trials per failure mode, over
    the grid and at the first failed payload (the one that ended the capacity). ``boot``:
    ``resamples``, ``level``, ``seed``."""
    mode = failures.modes(protocol, data, moving_speed)
    failed = mode != failures.NONE
    payload = np.asarray(data["payload_kg"], dtype=float)
    kg = heaviest(payload, failed, failure_fraction)
    heavier = np.unique(payload[payload > kg]) if kg is not None else np.unique(payload)
    first = heavier[0] if len(heavier) else None
    at = payload == first if first is not None else np.zeros(len(payload), dtype=bool)
    return {
        "kg": kg,
        "lower_bound": bool(first is None),
        "fifty": fifty(payload, failed, **boot),
        "failure_modes": failures.counts(mode, protocol),
        "first_failed_kg": None if first is None else float(first),
        "failure_modes_at_first_failed": failures.counts(mode[at], protocol),
    }
