"""Curriculum bookkeeping per training iteration (target: under 2 % of an iteration).

One iteration = ``record`` of every env's finished matchup + ``update()`` + ``sample`` of a
command for every env, on a 21 × 21 grid with all cells active (the worst case: every cell
is a player of the Elo update), 8192 envs. Timed per curriculum and device; CUDA timings
synchronise before reading the clock. Target: < 2 ms on CPU.

    python benchmarks/curriculum.py [--json out.json] [--envs 8192] [--cells 21] [--repeats 200]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import torch

from ahc.config import compose
from ahc.curriculum.factory import build_velocity_curriculum

TARGET_MS = 2.0


def grid_overrides(cells: int, resolution: float = 0.5) -> list[str]:
    half = cells * resolution / 2
    box = f"[{-half},{half}]"
    # Initial box = the whole grid, so that every cell is active (and an Elo participant).
    return [f"commands.{k}={box}" for k in ("vx_limits", "wz_limits", "initial_vx", "initial_wz")] + [
        f"commands.resolution=[{resolution},{resolution}]"
    ]


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def bench(name: str, device: torch.device, envs: int, cells: int, repeats: int, warmup: int) -> dict:
    cfg = compose([f"curriculum={name}", *grid_overrides(cells)])
    cur = build_velocity_curriculum(cfg, device)
    assert cur.grid.n_cells == cells * cells and bool(cur.active.all())
    g = torch.Generator(device=device).manual_seed(0)
    idx, cmd = cur.sample(envs)
    parts = {"record": [], "update": [], "sample": [], "total": []}
    for i in range(warmup + repeats):
        success = torch.rand(envs, generator=g, device=device) < torch.exp(-cmd[:, 0].abs())
        sync(device)
        t0 = time.perf_counter()
        cur.record(idx, success)
        sync(device)
        t1 = time.perf_counter()
        cur.update()
        sync(device)
        t2 = time.perf_counter()
        idx, cmd = cur.sample(envs)
        sync(device)
        t3 = time.perf_counter()
        if i >= warmup:
            for key, dt in (
                ("record", t1 - t0),
                ("update", t2 - t1),
                ("sample", t3 - t2),
                ("total", t3 - t0),
            ):
                parts[key].append(dt * 1e3)
    row = {"curriculum": name, "device": str(device), "envs": envs, "cells": cells * cells}
    for key, values in parts.items():
        row[f"{key}_ms_median"] = statistics.median(values)
    row["total_ms_p90"] = statistics.quantiles(parts["total"], n=10)[-1]
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--envs", type=int, default=8192)
    ap.add_argument("--cells", type=int, default=21, help="cells per grid axis")
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: torch's default)")
    ap.add_argument("--devices", default="cpu,cuda", help="comma list; cuda is skipped when absent")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)

    from rich.console import Console
    from rich.table import Table

    devices = [torch.device(d) for d in args.devices.split(",") if d != "cuda" or torch.cuda.is_available()]
    rows = [
        bench(n, d, args.envs, args.cells, args.repeats, args.warmup)
        for d in devices
        for n in ("elo", "grid")
    ]

    table = Table(
        title=f"curriculum record + update + sample, {args.envs} envs, {args.cells}×{args.cells} cells (median ms)"
    )
    for col in (
        "curriculum",
        "device",
        "record",
        "update",
        "sample",
        "total",
        "total p90",
        f"< {TARGET_MS:g} ms",
    ):
        table.add_column(col, justify="left" if col in ("curriculum", "device") else "right")
    for r in rows:
        ok = r["total_ms_median"] < TARGET_MS
        table.add_row(
            r["curriculum"], r["device"],
            *(f"{r[f'{k}_ms_median']:.3f}" for k in ("record", "update", "sample", "total")),
            f"{r['total_ms_p90']:.3f}", "[green]yes[/]" if ok else "[red]no[/]",
        )  # fmt: skip
    console = Console()
    console.print(table)
    meta = {
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "cpu": platform.processor() or platform.machine(),
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
        "repeats": args.repeats,
        "target_ms": TARGET_MS,
    }
    console.print(f"torch {meta['torch']}, {meta['threads']} CPU threads, cuda: {meta['cuda']}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "results": rows}, f, indent=2)
        console.print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
