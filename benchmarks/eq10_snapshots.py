"""Eq 10's win-rate statistics recomputed from a training run's curriculum snapshots.

usage: python benchmarks/eq10_snapshots.py RUN [--window 200] [--win-rate 0.45] [--every 250]

RUN is a run folder with `curriculum/iter_*.pt` (one iteration's per-cell `wins`, `games` and
the `active` set, every `train.snapshot_every` iterations) and `metrics.csv.gz`. The decayed
per-task counts of the `smoothed` and `won` statistics (ahc.curriculum.payload) are
approximated by letting each snapshot stand for its whole stretch of iterations: its counts
times Σ (1 − 1/ΔT)^age over the stretch, decayed since. The `smoothed` column beside the
run's logged `payload_win_stat` shows how close that comes. `ε held` is the logged v_max
growth below `payload.advance.epsilon` with the window filled. --win-rate is c as compared
(c · (1 − gate.reject_share)).
"""

import argparse
import pathlib
import sys

import pandas as pd
import torch

from ahc.curriculum.payload import smoothed_win_rate

EPSILON = 5e-4  # payload=staged: AdvanceCfg.epsilon (ahc/curriculum/config.py)


def replay(run: pathlib.Path, window: int) -> pd.DataFrame:
    files = sorted((run / "curriculum").glob("iter_*.pt"))
    if not files:
        raise SystemExit(f"error: {run}/curriculum has no iter_*.pt snapshots")
    keep = 1.0 - 1.0 / window
    wins = games = None
    last, rows = 0, []
    for f in files:
        s = torch.load(f, map_location="cpu", weights_only=False)
        it = int(s["iteration"])
        w, g, active = s["wins"].double().flatten(), s["games"].double().flatten(), s["active"].flatten()
        if wins is None:
            wins, games = torch.zeros_like(w), torch.zeros_like(w)
        stretch = it - last
        weight = (1.0 - keep**stretch) / (1.0 - keep)  # the stretch's iterations, decayed to `it`
        decay = keep**stretch
        wins = wins * decay + weight * w
        games = games * decay + weight * g
        last = it
        row = {"iteration": it, "active": int(active.sum())}
        for name in ("smoothed", "won"):
            row[name] = float(smoothed_win_rate(wins, games, active, name, window))
        row["won_cells"] = int((active & (wins >= keep**window)).sum())
        row["never_won_cells"] = int((active & (wins == 0)).sum())
        rows.append(row)
    return pd.DataFrame(rows).set_index("iteration")


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=pathlib.Path)
    p.add_argument("--window", type=int, default=200)
    p.add_argument("--win-rate", type=float, default=0.45)
    p.add_argument("--every", type=int, default=250)
    args = p.parse_args(argv)
    table = replay(args.run, args.window)
    metrics = pd.read_csv(args.run / "metrics.csv.gz").set_index("iteration")
    table["logged"] = metrics["payload_win_stat"].reindex(table.index)
    table["max_vx"] = metrics["max_vx"].reindex(table.index)
    held = (metrics["payload_vmax_growth"] < EPSILON) & (metrics.index > args.window)
    table["eps_held"] = held.reindex(table.index)
    first_eps = held.idxmax() if held.any() else None
    cols = ["active", "won_cells", "never_won_cells", "logged", "smoothed", "won", "max_vx", "eps_held"]
    shown = table[(table.index % args.every == 0) | (table.index == table.index[-1])]
    print(shown[cols].to_string(float_format=lambda x: f"{x:.3f}"))
    print(f"ε test first held at iteration {first_eps} (window {args.window}, ε {EPSILON:g})")
    for name in ("logged", "smoothed", "won"):
        above = table[(table[name] > args.win_rate) & table["eps_held"].fillna(False).astype(bool)]
        at = "never" if above.empty else f"first at snapshot {above.index[0]}"
        print(f"{name} > {args.win_rate:g} with ε held: {at}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
