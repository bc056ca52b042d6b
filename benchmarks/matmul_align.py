"""Do the first layers' odd input widths cost the PPO update? Matmuls as-is vs padded.

The update's arithmetic is mostly the first layers over the observation history: the actor and
the critic take 1590 + 5 = 1595 inputs, the adaptation module 1590. Neither is a multiple of 4,
so a float32 row is not 16-byte aligned, which tensor-core kernels prefer. This times, at one
minibatch's shapes (N envs × 24 steps / 4 minibatches), each first layer's forward matmul and its
weight gradient as shipped and with the input width rounded up to a multiple of --align, in the
precision training uses (TF32 on CUDA) and in bf16: what alignment alone is worth. The lever
(`algo.networks.align_inputs`) also pays for copying the input and weight into padded ones
and for slicing the weight's gradient back, so its figure is `ppo.py --align 8`'s update.

    python benchmarks/matmul_align.py --device cuda          # 8192 envs
    python benchmarks/matmul_align.py --device cpu --num-envs 64 --repeats 2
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
from ahc.envs.task_config import EnvCfg
from ahc.rl.config import PpoCfg

ALGO = OmegaConf.structured(PpoCfg)


def first_layers() -> dict[tuple[int, int], list[str]]:
    """(input width, first hidden width) → the networks with that first layer, as shipped."""
    history = EnvCfg().history * OBS_DIM
    nets, priv = ALGO.networks, len(PRIVILEGED_KEYS)
    layers: dict[tuple[int, int], list[str]] = {}
    for name, width, out in (
        ("actor", history + priv, nets.actor_hidden[0]),
        ("critic", history + priv, nets.critic_hidden[0]),
        ("adaptation", history, nets.adaptation_hidden[0]),
    ):
        layers.setdefault((width, int(out)), []).append(name)
    return layers


def padded(width: int, align: int) -> int:
    return -(-width // align) * align


def _time(fn, device: torch.device, repeats: int) -> float:
    """Median seconds of fn() over repeats, after two warm-up calls."""
    for _ in range(2):
        fn()
    times = []
    for _ in range(repeats):
        if device.type == "cuda":
            start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
            start.record()
            fn()
            end.record()
            end.synchronize()
            times.append(start.elapsed_time(end) / 1e3)
        else:
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def measure(device: torch.device, rows: int, width: int, out: int, dtype: torch.dtype, repeats: int) -> dict:
    """Forward (x Wᵀ) and weight-gradient (gᵀ x) matmul of one layer: ms and TFLOP/s."""
    gen = torch.Generator(device=device).manual_seed(0)
    x = torch.randn(rows, width, device=device, generator=gen).to(dtype)
    w = torch.randn(out, width, device=device, generator=gen).to(dtype)
    g = torch.randn(rows, out, device=device, generator=gen).to(dtype)
    flop = 2.0 * rows * width * out
    fwd = _time(lambda: torch.nn.functional.linear(x, w), device, repeats)
    wgrad = _time(lambda: g.t() @ x, device, repeats)
    return {
        "forward_ms": 1e3 * fwd,
        "wgrad_ms": 1e3 * wgrad,
        "forward_tflops": flop / fwd / 1e12,
        "wgrad_tflops": flop / wgrad / 1e12,
    }


def run(device: str, num_envs: int, repeats: int, align: int) -> list[dict]:
    dev = torch.device(device)
    if dev.type == "cuda":
        torch.set_float32_matmul_precision("high")  # TF32, training's default on CUDA
    rows = num_envs * ALGO.num_steps // ALGO.num_minibatches  # one minibatch
    dtypes = {"tf32" if dev.type == "cuda" else "fp32": torch.float32}
    if dev.type == "cuda":
        dtypes["bf16"] = torch.bfloat16
    results = []
    for (width, out), nets in first_layers().items():
        for label, dtype in dtypes.items():
            for w in (width, padded(width, align)):
                r = measure(dev, rows, w, out, dtype, repeats)
                results.append(
                    {"networks": nets, "precision": label, "rows": rows, "width": w, "out": out, **r}
                )
    return results


def per_update_ms(rows: list[dict]) -> float:
    """The first layers' forward + weight-gradient ms over one update (every minibatch step)."""
    steps = ALGO.num_epochs * ALGO.num_minibatches
    return steps * sum(len(r["networks"]) * (r["forward_ms"] + r["wgrad_ms"]) for r in rows)


def main(argv: list[str] | None = None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--device", choices=("cpu", "cuda"), default="cuda" if torch.cuda.is_available() else "cpu"
    )
    p.add_argument("--num-envs", type=int, default=8192)
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--align", type=int, default=8, help="pad the input width to a multiple of this")
    p.add_argument("--json", type=pathlib.Path, help="also write the results here")
    args = p.parse_args(argv)
    if args.device == "cuda" and not torch.cuda.is_available():
        sys.exit("error: --device cuda: CUDA is not available")
    if args.num_envs < 1 or args.repeats < 1 or args.align < 1:
        sys.exit("error: --num-envs, --repeats and --align must be positive")
    results = run(args.device, args.num_envs, args.repeats, args.align)
    name = torch.cuda.get_device_name() if args.device == "cuda" else "cpu"
    print(f"{name}, {results[0]['rows']} rows (one minibatch of {args.num_envs} envs)")
    print(
        f"{'networks':<17} {'prec':<5} {'width':>6} {'fwd ms':>8} {'TFLOP/s':>8} {'wgrad ms':>9} {'TFLOP/s':>8}"
    )
    for r in results:
        print(
            f"{'+'.join(r['networks']):<17} {r['precision']:<5} {r['width']:>6} {r['forward_ms']:>8.3f} "
            f"{r['forward_tflops']:>8.1f} {r['wgrad_ms']:>9.3f} {r['wgrad_tflops']:>8.1f}"
        )
    # Ratio of as-is to padded time, per layer and precision: > 1 means padding pays.
    for a, b in zip(results[::2], results[1::2], strict=True):
        as_is = a["forward_ms"] + a["wgrad_ms"]
        print(f"{'+'.join(a['networks'])} {a['precision']}: {a['width']} → {b['width']} inputs, "
              f"as-is / padded time {as_is / (b['forward_ms'] + b['wgrad_ms']):.2f}")  # fmt: skip
    for prec in dict.fromkeys(r["precision"] for r in results):
        as_is = per_update_ms([r for r in results[0::2] if r["precision"] == prec])
        pad = per_update_ms([r for r in results[1::2] if r["precision"] == prec])
        print(f"first layers over one update ({prec}): {as_is:.1f} ms as shipped, {pad:.1f} ms padded")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
