"""Whether a run's Elo policy rating cycles (docs/history.md, "Elo ratings at GPU scale").

The policy rating less its TREND-iteration centred mean: its periodogram, the strongest period
between PERIODS and its share of the detrended variance, the autocorrelation's highest peak at
lags in LAGS, the swing (95th minus 5th percentile), and whether that makes a cycle
(:func:`periodic`); the first study's runs had one at 57–58 iterations.
"""

from __future__ import annotations

import pathlib

import numpy as np
import pandas as pd

TREND = 101  # iterations of the centred mean taken off first: a rating still climbing is no cycle
LAGS = (30, 90)  # the autocorrelation lags searched, in iterations
PERIODS = (20.0, 200.0)  # the periodogram's periods reported, in iterations
MIN_ITERATIONS = TREND + LAGS[1]
# A cycle: half of the detrended variance comes back one period later, and the swing is at
# least 100 rating points, a tenth of the ~1000 (rating gaps −960 to +100) over which PFSP's
# Beta(1.8, 5) weight stays above a tenth of its mode: smaller swings barely move the sampling.
CYCLE_AUTOCORRELATION = 0.5
CYCLE_SWING = 100.0


def load_metrics(run: pathlib.Path) -> pd.DataFrame:
    for name in ("metrics.csv", "metrics.csv.gz"):
        if (run / name).is_file():
            return pd.read_csv(run / name)
    raise FileNotFoundError(f"{run}: no metrics.csv")


def detrend(x: np.ndarray) -> np.ndarray:
    """``x`` less its centred TREND-iteration mean, without the half-windows at either end."""
    half = TREND // 2
    return (x - np.convolve(x, np.ones(TREND) / TREND, mode="same"))[half:-half]


def rating_cycle(rating: np.ndarray) -> dict:
    """The cycle figures of a policy rating (at least MIN_ITERATIONS values, one per iteration):
    ``lag`` and ``autocorrelation`` of the detrended series' highest autocorrelation peak in LAGS,
    ``swing``, the periodogram (``periods``, ``power``) over PERIODS and its strongest ``period``
    with its ``period_share`` of the detrended variance."""
    x = detrend(np.asarray(rating, dtype=float))
    swing = float(np.ptp(np.percentile(x, [5, 95])))
    x = x - x.mean()
    ac = np.correlate(x, x, "full")[len(x) - 1 :]
    ac = ac / ac[0] if ac[0] > 0 else np.zeros_like(ac)
    lo, hi = LAGS
    lag = int(np.argmax(ac[lo:hi]) + lo)
    power = np.abs(np.fft.rfft(x)) ** 2
    freq = np.fft.rfftfreq(len(x))
    total = power[1:].sum()
    with np.errstate(divide="ignore"):
        periods = np.where(freq > 0, 1.0 / np.where(freq > 0, freq, 1.0), np.inf)
    band = (periods >= PERIODS[0]) & (periods <= PERIODS[1])
    peak = int(np.flatnonzero(band)[np.argmax(power[band])])
    return {
        "lag": lag,
        "autocorrelation": float(ac[lag]),
        "swing": swing,
        "period": float(periods[peak]),
        "period_share": float(power[peak] / total) if total > 0 else 0.0,
        "periods": periods[band],
        "power": power[band] / total if total > 0 else power[band],
    }


def periodic(cycle: dict) -> bool:
    """Whether :func:`rating_cycle`'s figures make a cycle (see CYCLE_AUTOCORRELATION)."""
    return cycle["autocorrelation"] >= CYCLE_AUTOCORRELATION and cycle["swing"] >= CYCLE_SWING
