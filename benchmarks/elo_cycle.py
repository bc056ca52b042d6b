"""The Elo curriculum's policy rating and mean win rate over training, and their cycle.

usage: python benchmarks/elo_cycle.py RUN [RUN ...] [--out docs/img/elo_cycle.png] [--after 600]

For each run (a folder with metrics.csv or metrics.csv.gz, or an `ahc curriculum-demo` folder,
whose Elo curve it takes from curves.csv), prints the dominant period of the policy rating
after iteration --after (its 101-iteration trend taken off, the autocorrelation's highest peak
between 30 and 90 iterations), the swing of the detrended rating and the 5th-95th percentiles
of the rating and the mean win rate there, and draws both over the whole run.
"""

import argparse
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ahc.eval import curriculum_check  # noqa: E402


def load(run: pathlib.Path) -> pd.DataFrame:
    for name in ("metrics.csv", "metrics.csv.gz"):
        if (run / name).is_file():
            return pd.read_csv(run / name)
    if (run / "curves.csv").is_file():  # an `ahc curriculum-demo` folder: its Elo curriculum
        d = pd.read_csv(run / "curves.csv")
        return d[d["curriculum"] == "elo"].reset_index(drop=True)
    raise FileNotFoundError(f"{run}: no metrics.csv (or a curriculum demo's curves.csv)")


# The detrending, lags and swing are ahc.eval.curriculum_check's (what the pilot's check prints).
MIN_ITERATIONS = curriculum_check.MIN_ITERATIONS


def cycle(x: np.ndarray) -> tuple[int, float, float]:
    """(lag, autocorrelation) of the detrended series' highest autocorrelation peak with lag in
    curriculum_check.LAGS, and its swing (95th minus 5th percentile); ``x`` has at least
    MIN_ITERATIONS values."""
    c = curriculum_check.rating_cycle(x)
    return c["lag"], c["autocorrelation"], c["swing"]


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=pathlib.Path)
    p.add_argument("--out", type=pathlib.Path)
    p.add_argument("--after", type=int, default=600)
    args = p.parse_args(argv)
    try:
        frames = {run.name: load(run) for run in args.runs}
    except FileNotFoundError as e:
        print(f"error: {e}")
        return 2
    fig, (ax_r, ax_w) = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for name, d in frames.items():
        if "policy_rating" not in d or d["policy_rating"].isna().all():
            print(f"{name}: no policy rating (not an Elo run)")
            continue
        ax_r.plot(d["iteration"], d["policy_rating"], lw=0.8, label=name)
        ax_w.plot(d["iteration"], d["mean_win_rate"], lw=0.8, label=name)
        late = d[d["iteration"] > args.after]
        if len(late) < MIN_ITERATIONS:
            print(f"{name}: fewer than {MIN_ITERATIONS} iterations after {args.after}")
            continue
        lag, ac, swing = cycle(late["policy_rating"].to_numpy())
        r5, r95 = np.percentile(late["policy_rating"], [5, 95])
        w5, w95 = np.percentile(late["mean_win_rate"], [5, 95])
        print(
            f"{name}: period {lag} iterations (autocorrelation {ac:.2f}), rating swing {swing:.0f}; "
            f"after iteration {args.after}, rating {r5:.0f}-{r95:.0f}, mean win rate "
            f"{w5:.2f}-{w95:.2f} (5th-95th pct)"
        )
    ax_r.set_ylabel("policy rating")
    ax_w.set_ylabel("mean win rate")
    ax_w.set_xlabel("training iteration")
    if ax_r.lines:
        ax_r.legend(frameon=False, ncol=3, fontsize=8)
    for ax in (ax_r, ax_w):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.out, dpi=100)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
