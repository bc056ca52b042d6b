"""Is MuJoCo Warp's stepping reproducible on this device? Two WarpSims built alike (same model,
payload, start state) are stepped with the same joint targets, with and without
``sim.deterministic`` and the CUDA graph; prints the first control step where their qpos differ
and how far apart they end. A GPU resume can only match bit for bit if this shows no difference.

usage: python3 benchmarks/device/det_sim.py [--device cuda] [--n 1024] [--steps 200]
"""

import argparse
import pathlib
import sys

import torch

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from sim_gpu import bench_payload, config, wiggle  # noqa: E402

from ahc.envs.sim import make_simulator  # noqa: E402


def compare(n: int, steps: int, device: str, deterministic: bool, graph: bool, overrides: list[str]) -> dict:
    cfg = config(n, device, [f"sim.deterministic={deterministic}", f"sim.graph={graph}", *overrides])
    sims = [make_simulator(cfg, n, torch.device(device)) for _ in range(2)]
    for s in sims:
        bench_payload(s)
    targets = wiggle(sims[0].robot, n, sims[0].device)
    first, first_gap, gap = None, 0.0, 0.0
    for k in range(steps):
        for s in sims:
            s.step(targets(k))
        gap = (sims[0].qpos - sims[1].qpos).abs().max().item()
        if gap > 0 and first is None:
            first, first_gap = k, gap
    return {"deterministic": deterministic, "graph": graph, "first_differing_step": first,
            "gap_there": first_gap, "final_gap": gap}  # fmt: skip


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--device", default="cuda")
    p.add_argument("--n", type=int, default=1024)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--deterministic", default="false,true", help="sim.deterministic values, comma-separated")
    p.add_argument("overrides", nargs="*", help="config overrides for both sims")
    args = p.parse_args(argv)
    rows = []
    for det in [v.strip() == "true" for v in args.deterministic.split(",")]:
        for graph in (True, False) if args.device.startswith("cuda") else (False,):
            r = compare(args.n, args.steps, args.device, det, graph, args.overrides)
            print(f"deterministic={det} graph={graph}: first differing step {r['first_differing_step']} "
                  f"(max |Δqpos| {r['gap_there']:.3g} there), {r['final_gap']:.3g} after {args.steps}", flush=True)  # fmt: skip
            rows.append(r)
    return rows


if __name__ == "__main__":
    main()
