"""Training throughput of runs from their metrics.csv: env steps per second of collection,
curriculum and update over each run's second half (compile and warm-up left out).

usage: python benchmarks/device/rate.py ROOT

Every metrics.csv below ROOT counts as one job: the first line is the jobs' sum (several jobs
sharing a GPU), then one line per job with its median seconds per iteration and last return.
"""

import pathlib
import sys

import pandas as pd


def second_half(metrics: pathlib.Path) -> tuple[float, pd.DataFrame]:
    d = pd.read_csv(metrics)
    d = d[d.iteration > d.iteration.max() / 2]
    steps = d.env_steps.diff().dropna().sum()
    return steps / (d.collect_s + d.curriculum_s + d.learn_s).iloc[1:].sum(), d


def main(argv=None) -> int:
    (root,) = argv if argv is not None else sys.argv[1:]
    runs = [second_half(m) for m in sorted(pathlib.Path(root).rglob("metrics.csv"))]
    rates = [r for r, _ in runs]
    print(
        f"{len(rates)} job(s): {sum(rates):,.0f} env steps/s in all ({', '.join(f'{r:,.0f}' for r in rates)})"
    )
    for r, d in runs:
        print(
            f"  {r:,.0f} env steps/s; learn {d.learn_s.median():.3f} s, collect {d.collect_s.median():.3f} s"
            f" per iteration; return {d.episode_return.iloc[-1]:.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
