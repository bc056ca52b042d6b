"""Time to a walking Go2: wall-clock from `ahc train` start to the first checkpoint whose
policy tracks 1 m/s (RMSE < --rmse over the trials that did not fall, falls < --falls per
episode: one trial is one episode of the tracking protocol at 0 kg).

usage: python benchmarks/time_to_walk.py RUN [--start EPOCH_S] [--trials 100]

Train with every checkpoint kept and a log line at each (benchmarks/device/time_to_walk.sh:
`train.checkpoint_every=K train.log_every=K train.keep_checkpoints=0`). The wall-clock of a
checkpoint is the time stamp of its `train k/N` log line; start-up is shown apart: from
--start (the shell's clock before `ahc train`, else the log's "run folder" line) to the first
recorded collection graph, which on a fresh machine is mostly Warp's kernel compilation (and
torch.compile's of the task step, with env.compile); the first iteration's time is shown beside
the later ones' (it holds the update's compile, with algo.compile).
Checkpoints are evaluated every --stride-th first (each evaluation builds its own
environment; on the H200 one by one they outlasted a 90 s budget); once one walks, those between it and the last sampled one
that did not are evaluated in turn, so the first walking checkpoint is found in about
N / stride + stride evaluations, assuming a policy that walks keeps walking. Its tracking.csv
lands in RUN/eval/, overwritten; each result line is printed as it comes.
"""

import argparse
import datetime
import pathlib
import re
import sys

import pandas as pd

STAMP = re.compile(r"^\[(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3})\]")


def _t(line: str) -> float | None:
    m = STAMP.match(line)
    return datetime.datetime.strptime(m.group(1), "%Y-%m-%d %H:%M:%S,%f").timestamp() if m else None


def log_times(log: pathlib.Path) -> tuple[float, float | None, dict[int, float]]:
    """(run folder line, first recorded collection graph, {iteration: time}) from train.log."""
    start, graph, at = None, None, {}
    for line in log.read_text(errors="replace").splitlines():
        t = _t(line)
        if t is None:
            continue
        if start is None and "run folder" in line:
            start = t
        if graph is None and "collection step recorded" in line:
            graph = t
        m = re.search(r" - train (\d+)/\d+ ", line)
        if m:
            at[int(m.group(1))] = t
    if start is None:
        raise ValueError(f"{log}: no 'run folder' line")
    return start, graph, at


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=pathlib.Path)
    p.add_argument("--start", type=float, help="epoch seconds when `ahc train` was started")
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--rmse", type=float, default=0.15)
    p.add_argument("--falls", type=float, default=0.05)
    p.add_argument("--stride", type=int, default=4, help="checkpoints apart in the first pass")
    a = p.parse_args(argv)
    if a.stride < 1:
        print(f"error: --stride={a.stride}: must be ≥ 1", file=sys.stderr)
        return 2
    from rich.console import Console

    from ahc.eval.runner import evaluate

    quiet = Console(quiet=True)

    log_start, graph, at = log_times(a.run / "train.log")
    start = a.start if a.start is not None else log_start
    iters = sorted(int(f.stem.split("_")[1]) for f in (a.run / "checkpoints").glob("iter_*.pt"))
    metrics = pd.read_csv(a.run / "metrics.csv").set_index("iteration")
    steps = metrics["env_steps"]
    print(f"start-up: {log_start - start:.1f} s to the run folder, "
          f"{(graph or log_start) - start:.1f} s to the first recorded graph")  # fmt: skip
    if {"collect_s", "learn_s"} <= set(metrics.columns) and len(metrics) > 1:
        # The first iteration also pays what compiles on first use (algo.compile's update).
        t = metrics.collect_s + metrics.learn_s
        print(f"first iteration: {t.iloc[0]:.1f} s (update {metrics.learn_s.iloc[0]:.1f} s), "
              f"the later ones {t.iloc[1:].median():.2f} s")  # fmt: skip
    iters = [k for k in iters if k in at]

    def walks(k: int) -> bool:
        evaluate(a.run, [f"checkpoint={k}", "eval.protocols=[tracking]", "eval.tracking.vx_cmd=[1.0]",
                         "eval.tracking.payloads_kg=[0]", f"eval.trials={a.trials}"], console=quiet)  # fmt: skip
        df = pd.read_csv(a.run / "eval" / "tracking.csv")
        falls = float(df.fell.mean())
        rmse = float(df.rmse[df.fell == 0].mean()) if (df.fell == 0).any() else float("nan")
        ok = rmse < a.rmse and falls < a.falls
        print(f"iteration {k:5d}  {steps.get(k, float('nan')) / 1e6:7.1f} M steps  {at[k] - start:7.1f} s"
              f"  RMSE {rmse:.3f} m/s  falls {falls:.2f}  {'walking' if ok else ''}", flush=True)  # fmt: skip
        return ok

    first, last_not = None, -1
    for i in range(a.stride - 1, len(iters) + a.stride - 1, a.stride):
        i = min(i, len(iters) - 1)
        if walks(iters[i]):
            first = i
            break
        last_not = i
    if first is None:
        print("no checkpoint met the criterion")
        return 1
    first = next((j for j in range(last_not + 1, first) if walks(iters[j])), first)
    k = iters[first]
    print(f"time to a walking Go2: {at[k] - start:.1f} s from `ahc train` "
          f"({at[k] - (graph or log_start):.1f} s after start-up), iteration {k}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
