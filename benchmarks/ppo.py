"""Benchmark of the learner alone: one PPO update, and act()+store() per env step.

The networks and settings of algo=ppo (ahc.rl.config.PpoCfg) as shipped and the task's shapes: the
observation history of env=velocity (30 steps × 53 numbers, 1590 inputs), z_p of 5,
12 actions, N envs × 24 steps per update.
The rollout is synthetic (random observations and rewards, a few terminations and time-outs):
an update's cost does not depend on what the numbers mean.

    python benchmarks/ppo.py                    # N=1024 on CPU, and N=8192 on CUDA when present
    python benchmarks/ppo.py --device cuda --num-envs 4096 --amp --json runs/bench/ppo.json
    python benchmarks/ppo.py --device cuda --matmul-precision highest   # true float32 matmuls
    python benchmarks/ppo.py --device cuda --compile       # forward and loss through torch.compile
    python benchmarks/ppo.py --device cuda --align 8       # first layers' inputs padded to 1592/1600
"""

from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import sys
import time

import torch
from omegaconf import OmegaConf

from ahc.envs.observations import OBS_DIM, PRIVILEGED_KEYS
from ahc.envs.task import StepResult
from ahc.envs.task_config import EnvCfg
from ahc.rl.config import PpoCfg
from ahc.rl.ppo import PPO
from ahc.rl.storage import Transition

# The task's shapes, so that the figures are those of a training run's update (until 2026-12-21
# this used 70 numbers a step, 2100 inputs, which docs/benchmarks.md's older rows still show).
HISTORY = EnvCfg().history
STEP_OBS, PRIV, ACTIONS = OBS_DIM, len(PRIVILEGED_KEYS), 12
DEFAULT_ENVS = {"cpu": 1024, "cuda": 8192}
# Synthetic episode ends per step: ~1 in 1000 steps each, as 20 s episodes at 50 Hz.
END_RATE = 1e-3


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _collect(ppo: PPO, obs, priv, gen) -> None:
    n, dev = ppo.num_envs, ppo.device
    for t in range(ppo.num_steps):
        action, log_prob, value = ppo.act(obs, priv)
        reward = torch.randn(n, device=dev, generator=gen)
        ends = torch.rand(2, n, device=dev, generator=gen) < END_RATE
        result = StepResult(obs, priv, reward, ends[0], ends[1], final_obs=None, final_priv=None)
        ppo.store(t, Transition(obs, priv, action, log_prob, value, result))


def _profile(ppo: PPO, obs, priv, gen) -> None:
    """Print the ops of one update by device (or CPU) time: where an update's time goes."""
    from torch.profiler import ProfilerActivity, profile

    _collect(ppo, obs, priv, gen)
    acts = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if ppo.device.type == "cuda" else [])
    with profile(activities=acts) as prof:
        ppo.update(obs, priv)
    key = "self_cuda_time_total" if ppo.device.type == "cuda" else "self_cpu_time_total"
    print(prof.key_averages().table(sort_by=key, row_limit=15))


def run(
    device: str,
    num_envs: int,
    repeats: int,
    amp: bool,
    profile: bool = False,
    precision: str | None = None,
    graph: bool | None = None,
    compiled: bool = False,
    align: int = 0,
) -> dict:
    """Median wall time of ``repeats`` updates (after one warm-up) and of act()+store()."""
    dev = torch.device(device)
    cfg = OmegaConf.structured(PpoCfg)
    cfg.amp = amp
    if precision is not None:
        cfg.matmul_precision = precision
    if graph is not None:
        cfg.cuda_graph = graph
    cfg.compile = compiled
    cfg.networks.align_inputs = align
    obs_dim = HISTORY * STEP_OBS
    ppo = PPO(cfg, obs_dim, PRIV, ACTIONS, num_envs, dev, seed=0)
    gen = torch.Generator(device=dev).manual_seed(0)
    obs = torch.randn(num_envs, obs_dim, device=dev, generator=gen)
    priv = torch.randn(num_envs, PRIV, device=dev, generator=gen)

    act_times, update_times = [], []
    for i in range(repeats + 1):
        _sync(dev)
        t0 = time.perf_counter()
        _collect(ppo, obs, priv, gen)
        _sync(dev)
        t1 = time.perf_counter()
        ppo.update(obs, priv)
        _sync(dev)
        t2 = time.perf_counter()
        if i:  # the first round warms up allocators and kernels (and compiles, with --compile)
            act_times.append((t1 - t0) / ppo.num_steps)
            update_times.append(t2 - t1)
    if profile:
        _profile(ppo, obs, priv, gen)
    update_s = statistics.median(update_times)
    samples = num_envs * ppo.num_steps
    return {
        "benchmark": "ppo_update",
        "device": device,
        "device_name": torch.cuda.get_device_name(dev) if dev.type == "cuda" else "cpu",
        "threads": torch.get_num_threads(),
        "amp": bool(ppo.amp),
        "matmul_precision": torch.get_float32_matmul_precision(),
        "cuda_graph": bool(ppo.use_update_graph),
        "compile": compiled,
        "align_inputs": align,
        "num_envs": num_envs,
        "samples": samples,
        "obs_dim": obs_dim,
        "update_ms": 1e3 * update_s,
        "update_ms_min": 1e3 * min(update_times),
        "samples_per_s": samples / update_s,
        "act_store_ms_per_step": 1e3 * statistics.median(act_times),
        "repeats": repeats,
        "torch": torch.__version__,
    }


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto",
                   help="auto: cpu, plus cuda when available")  # fmt: skip
    p.add_argument("--num-envs", type=int, help="default: 1024 on cpu, 8192 on cuda")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--amp", action="store_true", help="bf16 autocast (CUDA only)")
    p.add_argument("--matmul-precision", choices=("highest", "high", "medium"),
                   help="float32 matmuls on CUDA (default: algo.matmul_precision; high = TF32)")  # fmt: skip
    p.add_argument(
        "--eager", action="store_true", help="minibatch steps launched op by op (algo.cuda_graph=false)"
    )
    p.add_argument("--compile", action="store_true", help="torch.compile the forward and loss (algo.compile)")
    p.add_argument("--align", type=int, default=0,
                   help="pad the first layers' inputs to a multiple of this (algo.networks.align_inputs)")  # fmt: skip
    p.add_argument("--threads", type=int, help="torch CPU threads (default: torch's)")
    p.add_argument("--json", type=pathlib.Path, help="also write the results here")
    p.add_argument("--profile", action="store_true", help="also print a profile of one update")
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.device == "auto":
        devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    else:
        devices = [args.device]
    if "cuda" in devices and not torch.cuda.is_available():
        sys.exit("--device cuda: CUDA is not available")

    results = []
    print(
        f"{'device':<6} {'envs':>6} {'samples':>8} {'update ms':>10} {'samples/s':>11} {'act+store ms':>13}"
    )
    for device in devices:
        r = run(
            device,
            args.num_envs or DEFAULT_ENVS[device],
            args.repeats,
            args.amp,
            args.profile,
            args.matmul_precision,
            False if args.eager else None,
            args.compile,
            args.align,
        )
        results.append(r)
        print(
            f"{device:<6} {r['num_envs']:>6} {r['samples']:>8} {r['update_ms']:>10.1f} "
            f"{r['samples_per_s']:>11.0f} {r['act_store_ms_per_step']:>13.2f}"
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
