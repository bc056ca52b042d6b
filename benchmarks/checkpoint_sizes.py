"""What a training checkpoint holds, entry by entry in bytes, and how each entry grows with
env.num_envs; and what of it the portable checkpoint (ahc.portable) keeps.

usage: python benchmarks/checkpoint_sizes.py CKPT CKPT [...] [--envs 8192] [--depth 2]

Each CKPT is a checkpoint of one config at another env.num_envs (its fingerprint says which),
e.g. RUN/checkpoints/latest.pt of `ahc train experiment=study_v2 sim=warp sim.device=cpu
device=cpu env.num_envs=64 train.iterations=1` and of the same at 1024 envs. An entry's bytes
are its tensors' (numel × element size); its bytes per env are the line through the smallest
and the largest env count, extrapolated to --envs. The last lines give the files' own sizes
(torch.save's zip adds ~1 kB of records and alignment per tensor) and the portable checkpoint's.
"""

from __future__ import annotations

import argparse
import collections
import io
import pathlib
import sys

import torch

from ahc.portable import strip
from ahc.rundir import read_checkpoint


def entry_bytes(tree, depth: int, prefix: str = "", out=None) -> collections.Counter:
    """{entry path cut at ``depth`` levels: bytes of the tensors under it}."""
    out = collections.Counter() if out is None else out
    if isinstance(tree, torch.Tensor):
        out[prefix] += tree.numel() * tree.element_size()
    elif isinstance(tree, dict):
        for k, v in tree.items():
            name = f"{prefix}.{k}" if prefix else str(k)
            entry_bytes(v, depth - 1, name if depth > 0 else prefix, out)
    elif isinstance(tree, list | tuple):
        for v in tree:
            entry_bytes(v, depth, prefix, out)
    return out


def file_bytes(ckpt: dict) -> int:
    buf = io.BytesIO()
    torch.save(ckpt, buf)
    return buf.getbuffer().nbytes


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("checkpoints", type=pathlib.Path, nargs="+")
    p.add_argument("--envs", type=int, default=8192, help="the env count to extrapolate to")
    p.add_argument("--depth", type=int, default=2, help="entry levels to tell apart (ppo.model: 2)")
    a = p.parse_args(argv)
    ckpts = sorted(
        (read_checkpoint(path) for path in a.checkpoints), key=lambda c: c["fingerprint"]["env.num_envs"]
    )
    envs = [int(c["fingerprint"]["env.num_envs"]) for c in ckpts]
    if len(set(envs)) < 2:
        print("error: give checkpoints of two env.num_envs or more", file=sys.stderr)
        return 2
    sizes = [entry_bytes(c, a.depth) for c in ckpts]
    portable = [entry_bytes(strip(c), a.depth) for c in ckpts]

    def at(counts: list[collections.Counter], key: str | None) -> tuple[list[int], float, float]:
        got = [sum(c.values()) if key is None else c.get(key, 0) for c in counts]
        slope = (got[-1] - got[0]) / (envs[-1] - envs[0])
        return got, slope, got[-1] + slope * (a.envs - envs[-1])

    keys = sorted(set().union(*sizes), key=lambda k: -at(sizes, k)[2])
    head = " | ".join(f"{n} envs" for n in envs)
    print(f"| entry | {head} | per env | at {a.envs} envs | portable |")
    print("|---|" + "---|" * (len(envs) + 3))
    for key in [*[k for k in keys if at(sizes, k)[2] > 0], None]:
        got, slope, far = at(sizes, key)
        kept = at(portable, key)[2]
        name = "**all tensors**" if key is None else f"`{key}`"
        cells = " | ".join(f"{b:,}" for b in got)
        print(f"| {name} | {cells} | {slope:,.0f} | {far / 1e6:,.2f} MB | {kept / 1e6:,.2f} MB |")
    whole = [file_bytes(c) for c in ckpts]
    slim = [file_bytes(strip(c)) for c in ckpts]
    for label, got in (("checkpoint file", whole), ("portable file", slim)):
        slope = (got[-1] - got[0]) / (envs[-1] - envs[0])
        far = got[-1] + slope * (a.envs - envs[-1])
        print(
            f"{label}: {', '.join(f'{b:,}' for b in got)} bytes; {slope:,.0f} per env; {far / 1e6:.1f} MB at {a.envs}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
