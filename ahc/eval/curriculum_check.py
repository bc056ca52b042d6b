"""Two checks of a trained run's curricula: the Elo rating's cycle and the energy gate's share.

``python -m ahc.eval.curriculum_check RUN [--after 400] [--out DIR]`` prints :func:`rating_cycle`
of the policy rating (``RUN/metrics.csv``) and :func:`gate_bands` of the segment log, and writes
them to ``DIR`` (default ``RUN/eval/curriculum_check``)."""

from __future__ import annotations

import argparse
import json
import math
import pathlib

import numpy as np
import pandas as pd
import torch
from omegaconf import OmegaConf

from ahc.config import compose
from ahc.curriculum.gate import ABS_VX, GateParams, SegmentLog, band_index
from ahc.eval.gate_calibration import tracked_mask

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


def gate_bands(run: pathlib.Path) -> pd.DataFrame:
    """Per measured-|v_x| band of the run's gate (the ``gate`` group's when the run had one band):
    the log's tracked segments (the success test without its energy term, by the gate's own code)
    and the share of them the run's gate rejected (their logged verdict)."""
    seg = torch.load(run / "segments.pt", weights_only=True)
    params = GateParams.from_cfg(OmegaConf.load(run / ".hydra" / "config.yaml"))
    bands = params.bands if len(params.bands) > 1 else tuple(float(b) for b in compose().gate.bands)
    ok = tracked_mask(seg, params)
    means, _, _ = SegmentLog.as_means(seg)
    band = band_index(means[:, ABS_VX], torch.tensor(bands, dtype=torch.float64))
    rejected = ok & (seg["won"] == 0)
    rows = []
    for i, lo in enumerate(bands):
        sel = ok & (band == i)
        n = int(sel.sum())
        hi = f"{bands[i + 1]:g}" if i + 1 < len(bands) else ""
        share = float(rejected[sel].double().mean()) if n else math.nan
        rows.append({"band": f"{lo:g}-{hi}", "tracked": n, "rejected_share": share})
    n = int(ok.sum())
    rows.append(
        {
            "band": "all",
            "tracked": n,
            "rejected_share": float(rejected[ok].double().mean()) if n else math.nan,
        }
    )
    return pd.DataFrame(rows)


def _plot(cycle: dict, path: pathlib.Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.2), constrained_layout=True)
    ax.semilogx(cycle["periods"], cycle["power"], lw=1.0)
    ax.axvspan(50, 65, color="0.85", label="the first study's cycle (57–58)")
    ax.set(xlabel="period (iterations)", ylabel="share of detrended variance", title=title)
    ax.legend(frameon=False, fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m ahc.eval.curriculum_check", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("run", type=pathlib.Path, help="a run folder (metrics.csv, segments.pt)")
    p.add_argument("--after", type=int, default=400, help="iterations left out at the start")
    p.add_argument("--out", type=pathlib.Path, help="where to write (default RUN/eval/curriculum_check)")
    args = p.parse_args(argv)
    out = args.out or args.run / "eval" / "curriculum_check"
    try:
        metrics = load_metrics(args.run)
        if not (args.run / "segments.pt").is_file():
            raise FileNotFoundError(f"{args.run}: no segments.pt")
        out.mkdir(parents=True, exist_ok=True)
    except (FileNotFoundError, OSError) as e:
        print(f"error: {e}")
        return 2
    summary: dict = {"run": str(args.run), "after": args.after}
    late = metrics[metrics["iteration"] > args.after]
    rating = late["policy_rating"].to_numpy(dtype=float) if "policy_rating" in late else np.array([])
    if len(rating) < MIN_ITERATIONS or not np.isfinite(rating).all():
        print(
            f"Elo rating: fewer than {MIN_ITERATIONS} rated iterations after {args.after} (not an Elo run?)"
        )
    else:
        c = rating_cycle(rating)
        summary["elo"] = {k: v for k, v in c.items() if k not in ("periods", "power")} | {
            "cycle": periodic(c)
        }
        near = (c["periods"] >= 50) & (c["periods"] <= 65)
        summary["elo"]["share_50_65"] = float(c["power"][near].sum())
        print(
            f"Elo rating after iteration {args.after}: strongest period {c['period']:.0f} iterations "
            f"({c['period_share']:.0%} of the detrended variance; periods 50-65: "
            f"{summary['elo']['share_50_65']:.0%}), autocorrelation {c['autocorrelation']:.2f} at lag "
            f"{c['lag']}, swing {c['swing']:.0f}: {'a cycle' if periodic(c) else 'no cycle'}"
        )
        pd.DataFrame({"period": c["periods"], "share": c["power"]}).to_csv(
            out / "elo_spectrum.csv", index=False
        )
        _plot(c, out / "elo_spectrum.png", f"{args.run.name}: policy rating after iteration {args.after}")
    bands = gate_bands(args.run)
    bands.to_csv(out / "gate_bands.csv", index=False)
    summary["gate"] = bands.to_dict(orient="records")
    print("gate: share of the logged tracked segments rejected, per measured |v_x| band (m/s)")
    for r in bands.itertuples():
        share = "–" if r.tracked == 0 else f"{r.rejected_share:.1%}"
        print(f"  {r.band:>8}  {r.tracked:6d} tracked  {share:>6} rejected")
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
