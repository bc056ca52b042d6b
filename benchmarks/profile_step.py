"""Where the GPU time of one collection step goes: torch.profiler over eager task steps.

A replayed CUDA graph runs the same kernels as the eager step, so the eager step's per-op GPU
time is the graph's too (minus launch gaps). Prints the ops with the most GPU time, each with
the ``ahc`` source line that issued it, and the share of the step they take.

    python benchmarks/profile_step.py --n 8192 --steps 10 --out runs/bench/profile.txt
"""

from __future__ import annotations

import argparse
import pathlib
import sys
from collections import defaultdict

import torch
from torch.profiler import ProfilerActivity, profile

from ahc.config import compose

# On the CPU, aten ops that launch no kernel on a GPU (views, metadata, allocation): left out of
# the counts, as are ops that only call others, so that "ops per step" estimates GPU kernels.
NO_KERNEL = frozenset(
    "aten::" + op
    for op in (
        "as_strided view slice select unsqueeze squeeze permute expand reshape detach alias t "
        "transpose empty empty_strided empty_like to _unsafe_view lift_fresh resolve_conj "
        "resolve_neg unbind split split_with_sizes chunk narrow expand_as view_as flatten "
        "unflatten contiguous _reshape_alias result_type item _local_scalar_dense diagonal "
        "movedim lift set_"
    ).split()
)


def _cpu_kernel(e) -> bool:
    """Whether a CPU profiler event stands for a kernel a GPU would launch."""
    if not e.name.startswith("aten::") or e.name in NO_KERNEL:
        return False
    return not any(c.name.startswith("aten::") for c in e.cpu_children)


def _site(e) -> str:
    """The innermost ahc function above a profiler event: from its recorded stack, else from its
    parents (Python function events under ``with_stack``)."""
    for frame in e.stack or ():
        if "ahc/" in frame and "profile_step" not in frame:
            return frame.rsplit("ahc/", 1)[1]
    parent = e.cpu_parent
    while parent is not None:
        if "ahc/" in parent.name and "profile_step" not in parent.name:
            return parent.name.rsplit("ahc/", 1)[1]
        parent = parent.cpu_parent
    return "outside ahc"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("overrides", nargs="*")
    p.add_argument("--n", type=int, default=8192)
    p.add_argument("--steps", type=int, default=10)
    p.add_argument("--top", type=int, default=40)
    p.add_argument("--out", type=pathlib.Path)
    p.add_argument(
        "--device", default="cuda", help="cuda, or cpu (Warp's CPU device: CPU time, to check the script)"
    )
    args = p.parse_args(argv)
    if args.device == "cuda" and not torch.cuda.is_available():
        sys.exit("--device cuda: CUDA is not available")
    cuda = args.device == "cuda"
    from ahc.curriculum.factory import build_curricula
    from ahc.envs.sim import make_simulator
    from ahc.envs.task import VelocityTask
    from ahc.rl.ppo import PPO
    from ahc.rl.storage import Transition

    # sim.graph=false on a GPU: in Warp's own graph the solver's iterations run in a conditional
    # node (wp.capture_while), and an H100 profile then saw 3.6 ms of Warp kernels a step where raw
    # physics takes 8.4 ms. Launched one by one, each is an event. (The CPU profile counts torch
    # ops only, and Warp's CPU launches one by one are ~6x slower.)
    cfg = compose(["sim=warp", f"sim.device={args.device}", f"device={args.device}", f"env.num_envs={args.n}",
                   *(["sim.graph=false"] if cuda else []), *args.overrides])  # fmt: skip
    dev = torch.device(args.device)
    sync = torch.cuda.synchronize if cuda else (lambda: None)
    sim = make_simulator(cfg, args.n, dev)
    v, pl, g = build_curricula(cfg, num_envs=args.n, device=dev)
    task = VelocityTask(cfg, sim, v, pl, g, seed=0)
    ppo = PPO(cfg.algo, task.num_obs, task.num_priv, task.num_actions, args.n, dev, seed=0)
    obs, priv = task.reset()

    def step(t: int):
        nonlocal obs, priv
        action, log_prob, value = ppo.act(obs, priv)
        r = task.step(action)
        ppo.store(t % ppo.num_steps, Transition(obs, priv, action, log_prob, value, r))
        obs, priv = r.obs, r.priv

    for t in range(20):
        step(t)
    sync()
    activities = [ProfilerActivity.CPU, *([ProfilerActivity.CUDA] if cuda else [])]
    # verbose: without it a GPU run's events came back with neither stack nor Python parents
    # (H100, torch 2.11: every op "outside ahc"), pytorch/pytorch#100253.
    verbose = torch._C._profiler._ExperimentalConfig(verbose=True)
    with profile(activities=activities, with_stack=True, experimental_config=verbose) as prof:
        for t in range(args.steps):
            step(t)
        sync()

    # Device time per (op, innermost ahc function above it in the Python call tree). On a GPU a
    # kernel's own event has no Python parent: its time and count go to the op that launched it
    # (FunctionEvent.kernels), and kernels no torch op launched (Warp's) to a line of their own.
    per_site: dict[tuple[str, str], list[float]] = defaultdict(lambda: [0.0, 0])
    total = 0.0
    events = prof.events()
    for e in events:
        if cuda:
            if e.device_type != torch.autograd.DeviceType.CPU or not e.kernels:
                continue
            t, n = sum(k.duration for k in e.kernels), len(e.kernels)
        else:
            t, n = e.self_cpu_time_total, 1
            if t <= 0 or not _cpu_kernel(e):
                continue
        cell = per_site[(e.name, _site(e))]
        cell[0] += t
        cell[1] += n
        total += t
    if cuda:
        launched = [e for e in events if e.device_type == torch.autograd.DeviceType.CUDA]
        rest = sum(e.time_range.elapsed_us() for e in launched) - total
        per_site[("kernels no torch op launched", "mujoco_warp")] = [rest, len(launched) - sum(
            c for _, c in per_site.values())]  # fmt: skip
        total += rest
    lines = [f"{args.n} envs, {args.steps} steps: {'GPU' if cuda else 'CPU'} busy {total / 1e3 / args.steps:.2f} "
             f"ms per step (ops' self {'device' if cuda else 'CPU'} time)", f"{'ms/step':>8} {'share':>6} {'calls':>6}  op  @ site"]  # fmt: skip
    for (key, site), (gpu, count) in sorted(per_site.items(), key=lambda kv: -kv[1][0])[: args.top]:
        lines.append(
            f"{gpu / 1e3 / args.steps:8.3f} {100 * gpu / total:5.1f}% {count // args.steps:6d}  {key}  @ {site}"
        )
    # Kernels per step by file: on a GPU each is a launch, and a replayed graph still pays a
    # few microseconds between consecutive ones; what fusing a file's work would remove.
    by_file: dict[str, list[float]] = defaultdict(lambda: [0.0, 0])
    for (_, site), (gpu, count) in per_site.items():
        by_file[site.split("(")[0]][0] += gpu
        by_file[site.split("(")[0]][1] += count
    kernels = sum(c for _, c in by_file.values())
    lines.append(
        f"\nper source file ({kernels // args.steps} {'kernels' if cuda else 'ops'} per step in all):"
    )
    if not cuda:  # a torch.compile'd function's fused loops run inside one such call each
        fused = sum(e.name.startswith("## Call CompiledFxGraph") for e in prof.events())
        lines.insert(-1, f"torch.compile'd graphs called per step: {fused / args.steps:g} (not in the ops)")
    for f, (gpu, count) in sorted(by_file.items(), key=lambda kv: -kv[1][0]):
        lines.append(f"{gpu / 1e3 / args.steps:8.3f} ms {count // args.steps:6d} per step  {f}")
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
