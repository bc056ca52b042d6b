"""One hash of what a run computed, for "bit-identical before and after" checks of a refactor.

usage: python benchmarks/run_fingerprint.py RUN_FOLDER [--verbose]

Hashes every tensor and number of the latest checkpoint (the config excluded) and metrics.csv
without its wall-clock columns. Two CPU runs of the same command on the same machine give the
same hash; a changed number anywhere gives another.
"""

import argparse
import hashlib
import io
from pathlib import Path

import pandas as pd
import torch

TIMING = ["steps_per_s", "collect_s", "curriculum_s", "learn_s"]


def _leaves(x, prefix=""):
    if isinstance(x, dict):
        for k in sorted(x, key=str):
            if prefix == "" and k == "config":
                continue
            yield from _leaves(x[k], f"{prefix}/{k}")
    elif isinstance(x, (list, tuple)):
        for i, v in enumerate(x):
            yield from _leaves(v, f"{prefix}[{i}]")
    else:
        yield prefix, x


def _digest(value) -> str:
    h = hashlib.sha256()
    if isinstance(value, torch.Tensor):
        t = value.detach().cpu().contiguous().reshape(-1)
        h.update(str((t.dtype, tuple(t.shape))).encode())
        h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    else:
        h.update(repr(value).encode())
    return h.hexdigest()[:16]


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("run", type=Path)
    p.add_argument("--verbose", action="store_true")
    a = p.parse_args()
    ckpt = torch.load(a.run / "checkpoints" / "latest.pt", weights_only=False, map_location="cpu")
    total = hashlib.sha256()
    for name, value in _leaves(ckpt):
        d = _digest(value)
        total.update(f"{name}={d}\n".encode())
        if a.verbose:
            print(f"{d}  {name}")
    metrics = pd.read_csv(a.run / "metrics.csv").drop(columns=TIMING, errors="ignore")
    buf = io.StringIO()
    metrics.to_csv(buf, index=False, float_format="%.17g")
    m = hashlib.sha256(buf.getvalue().encode()).hexdigest()[:16]
    print(f"checkpoint {total.hexdigest()[:16]}  metrics {m}  ({len(metrics)} rows)")


if __name__ == "__main__":
    main()
