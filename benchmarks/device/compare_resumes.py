"""Compare two continuations of one checkpoint: is a resumed run's continuation reproducible?

Copies of one run folder resumed twice give two ``metrics.csv``; the rows after the
checkpoint's iteration are compared column by column, timing columns left out.

    python benchmarks/device/compare_resumes.py A/metrics.csv B/metrics.csv ITERATION
"""

from __future__ import annotations

import argparse

import pandas as pd


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("a")
    p.add_argument("b")
    p.add_argument("iteration", type=int, help="the checkpoint's iteration: rows after it are compared")
    args = p.parse_args()
    a, b = pd.read_csv(args.a), pd.read_csv(args.b)
    timing = [c for c in a.columns if c.endswith("_s")]  # steps_per_s, collect_s, learn_s, ...
    a = a[a.iteration > args.iteration].drop(columns=timing).reset_index(drop=True)
    b = b[b.iteration > args.iteration].drop(columns=timing).reset_index(drop=True)
    print("rows after the checkpoint:", len(a), len(b))
    if len(a) != len(b) or len(a) == 0:
        raise SystemExit("the continuations differ in length (or are empty)")
    num = a.select_dtypes("number").columns
    same = (a[num] == b[num]) | (a[num].isna() & b[num].isna())
    print("identical:", bool(same.all().all()))
    diff = (a[num] - b[num]).abs().max()
    print("max |A - B| per differing column:")
    print(diff[diff > 0].to_string() if (diff > 0).any() else "  none")


if __name__ == "__main__":
    main()
