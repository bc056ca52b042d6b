"""Does a speed lever change learning? Each lever run against the shipped run of its seed,
beside the distance between two shipped seeds.

usage: python benchmarks/learning_match.py SHIPPED_ROOT LEVER_ROOT [LEVER_ROOT ...]
           [--column episode_return]

Every ROOT holds run folders (metrics.csv and .hydra/config.yaml); runs pair by seed, and
SHIPPED_ROOT needs two seeds or more. A lever that only rounds differently (torch.compile's
fused kernels, TF32) makes a run diverge from its seed's shipped run the way another seed
would, no more: a lever is "within seed noise" when its distance is at most the mean distance
between two shipped seeds. A distance is the mean |a - b| over iterations of the two curves,
each smoothed by a rolling mean over a tenth of the run (at least 3 iterations).
"""

from __future__ import annotations

import argparse
import itertools
import pathlib
import sys

import pandas as pd
from omegaconf import OmegaConf


def curves(root: pathlib.Path, column: str) -> dict[int, pd.Series]:
    """Seed -> smoothed ``column`` by iteration, for every run below ``root``."""
    out = {}
    for m in sorted(root.rglob("metrics.csv")):
        seed = int(OmegaConf.load(m.parent / ".hydra" / "config.yaml").seed)
        d = pd.read_csv(m).set_index("iteration")[column].dropna()
        if seed in out:
            print(f"error: two runs of seed {seed} under {root}", file=sys.stderr)
            raise SystemExit(2)
        out[seed] = d.rolling(max(3, len(d) // 10), min_periods=1).mean()
    return out


def distance(a: pd.Series, b: pd.Series) -> float:
    both = a.index.intersection(b.index)
    return float((a[both] - b[both]).abs().mean())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("shipped", type=pathlib.Path)
    p.add_argument("levers", type=pathlib.Path, nargs="+")
    p.add_argument("--column", default="episode_return")
    args = p.parse_args(argv)
    base = curves(args.shipped, args.column)
    if len(base) < 2:
        print(f"error: {args.shipped} needs runs of two seeds (has {sorted(base)})", file=sys.stderr)
        return 2
    pairs = [distance(base[a], base[b]) for a, b in itertools.combinations(sorted(base), 2)]
    noise = sum(pairs) / len(pairs)
    if noise == 0:
        print(f"error: the shipped seeds gave the same {args.column} curve", file=sys.stderr)
        return 2
    print(
        f"{args.column}: shipped seeds {sorted(base)} differ by {noise:.3f} on average "
        f"({min(pairs):.3f}–{max(pairs):.3f}; mean |Δ| of smoothed curves)"
    )
    for root in args.levers:
        for seed, curve in sorted(curves(root, args.column).items()):
            if seed not in base:
                print(f"  {root}: seed {seed} has no shipped run to compare with")
                continue
            d = distance(curve, base[seed])
            verdict = "within seed noise" if d <= noise else "beyond seed noise"
            print(
                f"  {root} seed {seed}: {d:.3f} from shipped ({d / noise:.2f} of the seeds' distance), "
                f"last {curve.iloc[-1]:.2f} vs {base[seed].iloc[-1]:.2f}: {verdict}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
