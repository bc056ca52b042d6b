"""A training run's curves from its ``metrics.csv``: episode return, active command area, steps/s.

python benchmarks/device/plot_training.py RUN/metrics.csv docs/img/gpu_training.png
"""

from __future__ import annotations

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

PANELS = (
    ("episode_return", "episode return", "reward"),
    ("active_area", "(m/s)·(rad/s)", "active command area"),
    ("steps_per_s", "env steps/s", "throughput"),
)
SUMMARY = [
    "iteration",
    "env_steps",
    "steps_per_s",
    "episode_return",
    "active_area",
    "policy_rating",
    "max_vx",
    "payload_stage",
]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("metrics")
    p.add_argument("out")
    p.add_argument("--dpi", type=int, default=110)
    args = p.parse_args()
    m = pd.read_csv(args.metrics)
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4 * len(PANELS), 3.2), dpi=args.dpi)
    x = m.env_steps / 1e6
    for ax, (col, unit, title) in zip(axes, PANELS, strict=True):
        ax.plot(x, m[col])
        ax.set(xlabel="env steps (M)", ylabel=unit, title=title)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)
    rows = sorted({0, len(m) // 4, len(m) // 2, 3 * len(m) // 4, len(m) - 1})
    print(m[[c for c in SUMMARY if c in m.columns]].iloc[rows].to_string(index=False))
    print(
        f"steps/s: median {m.steps_per_s.median():,.0f}, wall {m[['collect_s', 'curriculum_s', 'learn_s']].sum().sum():,.0f} s "
        f"of collection, curriculum and learning over {len(m)} iterations"
    )


if __name__ == "__main__":
    main()
