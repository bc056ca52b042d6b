"""MuJoCo Warp throughput at 4096 and 8192 envs (docs/benchmarks.md): bare physics → WarpSim → task → training.

Columns per env count, each its own try/except (a failure is reported, the others still run),
each timed for ``--seconds`` after warm-up steps (graph capture, first replays) out of timing:

- ``raw``: bare ``mujoco_warp`` physics of the same model (the Go2 + payload, the per-world
  batched fields of ``WarpSim``, the configured solver): a graph-captured loop of
  ``decimation`` × ``mjw.step`` per control step, controls written by one torch op, nothing
  else. Also at each ``--raw-iterations`` (solver iterations cap), to price the accuracy.
- ``sim``: ``WarpSim.step`` alone (its output / power / overflow kernels, in the graph).
- ``task``: ``VelocityTask.step`` with the curricula and the PPO actor's ``act`` (inference), as
  the trainer runs it (``ahc.rl.rollout``: replayed as one CUDA graph under
  ``train.cuda_graph=auto``); ``task_eager``: the same step launched op by op.
- ``train``: PPO iterations end to end (``Trainer._iteration``: 24 steps of collection + storage,
  curriculum update, PPO update), in a temporary run folder, for ``--train-seconds``; ``late``:
  its second half alone. A run speeds up as its policy learns (an H100 went from 585 k
  at iteration 20 to 650 k at 200), so a few seconds from a fresh policy understate a run's rate.

Env steps/s = envs × control steps / s (physics steps/s = that × decimation). The first Warp
step of a fresh machine compiles the kernels (~70 s on an H100): that happens in the first
column's warm-up, outside any timing (its ``wall_s`` includes it). ``sim`` also reports the peak
contact / constraint-row use against the capacities and how often the solver hit its cap.

Peak GPU memory per column (CUDA only; ``peak_gpu_bytes`` in the JSON, the train column's in the
table): torch's allocator (``max_memory_allocated``: the task's, PPO's and the storage's tensors,
the recorded graphs' pools) plus Warp's (the simulator's and mujoco_warp's arrays, which Warp takes
from the CUDA driver's default memory pool: that pool's used-memory high-water mark), each reset
before the column. The sum of two peaks bounds their joint peak from above; neither counts the
CUDA context, loaded kernels, or torch's cached but unallocated blocks.

The table is printed, and the JSON written, after every env count: a run cut short by a timeout
keeps the counts it finished.

    python benchmarks/sim_gpu.py --json runs/bench/sim_gpu.json          # on the GPU machine
    python benchmarks/sim_gpu.py --device cpu --n 8 --seconds 2          # the logic, on a CPU
    python benchmarks/sim_gpu.py sim.cone=pyramidal sim.impratio=1       # any config override
    python benchmarks/sim_gpu.py --n 2048 4096 8192 --columns raw,task,train experiment=paper
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import pathlib
import platform
import sys
import tempfile
import time
import traceback
from collections.abc import Callable

import numpy as np
import torch
from omegaconf import OmegaConf
from rich.console import Console
from rich.table import Table

from ahc.config import compose

# A payload mid-way through the curriculum's range, so contacts carry a realistic load.
BENCH_PAYLOAD_KG = 8.0
# Joint-target wiggle (rad) around the default pose at this frequency: feet make and break contact.
WIGGLE_RAD, WIGGLE_HZ = 0.15, 1.5
# Control steps (raw / sim / task) or PPO iterations (train) run before the clock starts.
WARMUP_STEPS, WARMUP_ITERATIONS = 20, 1
COLUMNS = ("raw", "act", "sim", "task", "task_eager", "train")


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def config(n: int, device: str, overrides: list[str]):
    return compose(["sim=warp", f"sim.device={device}", f"device={device}", f"env.num_envs={n}", *overrides])


def timed(
    step: Callable[[int], None], device: torch.device, seconds: float, warmup: int
) -> tuple[int, float]:
    """Run ``step(k)`` ``warmup`` times, then as often as fits in ``seconds``; (count, elapsed)."""
    for k in range(warmup):
        step(k)
    sync(device)
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds or count == 0:
        step(warmup + count)
        count += 1
        if count % 10 == 0:
            sync(device)  # keep the clock honest: queued GPU work is finished before it is read
    sync(device)
    return count, time.perf_counter() - start


def wiggle(robot, n: int, device: torch.device) -> Callable[[int], torch.Tensor]:
    q0 = torch.as_tensor(robot.default_joint_pos, dtype=torch.float32, device=device)
    phase = torch.rand(n, q0.numel(), generator=torch.Generator().manual_seed(0)).to(device) * 2 * math.pi
    w = 2 * math.pi * WIGGLE_HZ * 0.02

    def targets(k: int) -> torch.Tensor:
        return q0 + WIGGLE_RAD * torch.sin(phase + w * k)

    return targets


def bench_payload(sim) -> None:
    from ahc.envs.sim.base import SimParams

    n, dev = sim.num_envs, sim.device
    ones = torch.ones(n, device=dev)
    sim.set_params(
        torch.ones(n, dtype=torch.bool, device=dev),
        SimParams(payload_mass=BENCH_PAYLOAD_KG * ones, payload_com=torch.zeros(n, 3, device=dev),
                  friction=ones, contact_damping=ones, kp_factor=ones, kd_factor=ones,
                  motor_strength=torch.ones(n, 12, device=dev)),
    )  # fmt: skip


# The CUDA driver's memory-pool attribute of the used bytes' high-water mark (CUmemPool_attribute).
_CU_MEMPOOL_ATTR_USED_MEM_HIGH = 8


class PeakMemory:
    """One column's peak GPU memory: torch's allocated bytes and Warp's (the default pool's)."""

    def __init__(self, device: torch.device):
        import ctypes

        import warp as wp

        self.device = device
        self.ordinal = device.index if device.index is not None else torch.cuda.current_device()
        wp.init()
        self.warp_pool = bool(wp.is_mempool_enabled(f"cuda:{self.ordinal}"))
        # torch on cudaMallocAsync would put its tensors in the same pool: counted twice.
        self.torch_in_pool = torch.cuda.get_allocator_backend() == "cudaMallocAsync"
        driver = ctypes.CDLL("libcuda.so.1")
        handle, self._pool = ctypes.c_int(), ctypes.c_void_p()
        for name, args in (("cuDeviceGet", (ctypes.byref(handle), self.ordinal)),
                           ("cuDeviceGetDefaultMemPool", (ctypes.byref(self._pool), handle))):  # fmt: skip
            if getattr(driver, name)(*args) != 0:
                raise RuntimeError(f"{name} failed")
        self._set = driver.cuMemPoolSetAttribute

    def reset(self) -> None:
        import ctypes

        torch.cuda.reset_peak_memory_stats(self.device)
        zero = ctypes.c_uint64(0)  # the driver resets a high-water mark to what is in use now
        if self._set(self._pool, _CU_MEMPOOL_ATTR_USED_MEM_HIGH, ctypes.byref(zero)) != 0:
            raise RuntimeError("cuMemPoolSetAttribute failed")

    def read(self) -> dict:
        import warp as wp

        sync(self.device)
        t = int(torch.cuda.max_memory_allocated(self.device))
        w = int(wp.get_mempool_used_mem_high(f"cuda:{self.ordinal}"))
        return {"peak_gpu_bytes": t + w, "peak_torch_bytes": t, "peak_warp_bytes": w,
                "warp_mempool": self.warp_pool, "torch_in_warp_pool": self.torch_in_pool}  # fmt: skip


# ----------------------------------------------------------------------------- columns


def raw_physics(cfg, n: int, seconds: float, iterations: int | None = None) -> dict:
    """Graph-captured ``decimation`` × ``mjw.step``: the model and fields of WarpSim, no task logic."""
    import mujoco_warp as mjw
    import warp as wp

    from ahc.envs.robots import build_robot
    from ahc.envs.sim.warp_gpu import BATCHED_FIELDS, WarpSim

    sim_cfg = cfg.sim if iterations is None else OmegaConf.merge(cfg.sim, {"iterations": iterations})
    # WarpSim sets the payload fields and mass-derived constants exactly; its model and data are
    # then stepped by a bare loop of mjw.step (WarpSim's own graphs and kernels are not used).
    sim = WarpSim(
        build_robot(cfg.robot, sim_cfg), OmegaConf.merge(sim_cfg, {"graph": False}), n, cfg.sim.device
    )
    bench_payload(sim)
    assert all(getattr(sim.model, f).shape[0] == n for f in BATCHED_FIELDS)
    dev, dec = sim.device, sim.decimation
    m, d = sim.model, sim.data
    ctrl = sim._ctrl
    targets = wiggle(sim.robot, n, dev)

    def substeps() -> None:
        for _ in range(dec):
            mjw.step(m, d)

    graph = sim._record(substeps) if bool(cfg.sim.graph) else None

    def control_step(k: int) -> None:
        ctrl.copy_(targets(k))
        with sim._scope():
            if graph is not None:
                wp.capture_launch(graph)
            else:
                substeps()

    count, elapsed = timed(control_step, dev, seconds, WARMUP_STEPS)
    finite = bool(torch.isfinite(sim.qpos).all())
    env = count * n / elapsed
    out = {"env_steps_per_s": env, "physics_steps_per_s": env * dec, "ms_per_step": 1e3 * elapsed / count,
           "steps": count, "graph": graph is not None, "finite": finite,
           "solver_iterations": int(sim_cfg.iterations)}  # fmt: skip
    return out


def actuator_law(cfg, n: int, seconds: float) -> dict:
    """The actuator's own kernels alone (``actuator=network``, ``dc_motor``): ``decimation`` × one
    physics step's torque law on a standing state, graph-captured, no physics. What the law adds
    to a control step's GPU time, apart from what a weaker actuator changes in the physics."""
    import warp as wp

    from ahc.envs.sim import make_simulator

    sim = make_simulator(cfg, n, cfg.sim.device)
    law = sim._actuator
    if law is None:
        return {"skipped": "ideal_pd is MuJoCo's servos: no kernels of its own"}
    d, dec = sim.data, sim.decimation
    targets = wiggle(sim.robot, n, sim.device)

    def substeps() -> None:
        for _ in range(dec):
            law.launch(d)

    graph = sim._record(substeps) if bool(cfg.sim.graph) else None

    def control_step(k: int) -> None:
        law.target_t.copy_(targets(k))
        with sim._scope():
            if graph is not None:
                wp.capture_launch(graph)
            else:
                substeps()

    count, elapsed = timed(control_step, sim.device, seconds, WARMUP_STEPS)
    return {"env_steps_per_s": count * n / elapsed, "ms_per_step": 1e3 * elapsed / count, "steps": count,
            "graph": graph is not None, "actuator": sim.actuator.name}  # fmt: skip


def sim_step(cfg, n: int, seconds: float) -> dict:
    """``WarpSim.step`` on wiggle targets (its graph: physics + power / guard / output kernels)."""
    from ahc.envs.sim import make_simulator

    sim = make_simulator(cfg, n, cfg.sim.device)
    bench_payload(sim)
    targets = wiggle(sim.robot, n, sim.device)
    sim.check_every = 0  # one check below, outside the timing

    count, elapsed = timed(lambda k: sim.step(targets(k)), sim.device, seconds, WARMUP_STEPS)
    report = sim.check()
    env = count * n / elapsed
    return {"env_steps_per_s": env, "physics_steps_per_s": env * sim.decimation,
            "ms_per_step": 1e3 * elapsed / count, "steps": count, "graph": sim.use_graph,
            "finite": bool(torch.isfinite(sim.qpos).all()), **_usage(report, n, (WARMUP_STEPS + count) * sim.decimation)}  # fmt: skip


def task_step(cfg, n: int, seconds: float, graph=None) -> dict:
    """``VelocityTask.step`` with curricula, resets, rewards, and the PPO actor choosing actions;
    ``graph``: ``train.cuda_graph`` (default: the config's)."""
    from ahc.curriculum.factory import build_curricula
    from ahc.envs.sim import make_simulator
    from ahc.envs.task import VelocityTask
    from ahc.rl.ppo import PPO
    from ahc.rl.rollout import RolloutStep

    dev = torch.device(cfg.sim.device)
    sim = make_simulator(cfg, n, dev)
    velocity, payload, gate = build_curricula(cfg, num_envs=n, device=dev)
    task = VelocityTask(cfg, sim, velocity, payload, gate, seed=int(cfg.seed))
    ppo = PPO(cfg.algo, task.num_obs, task.num_priv, task.num_actions, n, dev, seed=int(cfg.seed))
    state = {"obs": None, "priv": None}
    state["obs"], state["priv"] = task.reset()
    mode = cfg.train.cuda_graph if graph is None else graph
    rollout = RolloutStep(ppo, task, mode=mode, warmup=int(cfg.train.cuda_graph_warmup))

    def control_step(k: int) -> None:
        r = rollout(state["obs"], state["priv"]).result
        state["obs"], state["priv"] = r.obs, r.priv

    count, elapsed = timed(control_step, dev, seconds, WARMUP_STEPS)
    stats = task.stats.pop()
    env = count * n / elapsed
    return {"env_steps_per_s": env, "ms_per_step": 1e3 * elapsed / count, "steps": count,
            "cuda_graph": rollout.recorded, "episodes_ended": stats["episodes"],
            "blowups": stats["blowups"]}  # fmt: skip


def train_iterations(cfg, n: int, seconds: float) -> dict:
    """PPO iterations end to end, as ``ahc train`` runs them (no checkpoint or log writes)."""
    from ahc.placement import Placement
    from ahc.rundir import RunDir
    from ahc.training import Trainer

    with tempfile.TemporaryDirectory(prefix="ahc-bench-") as tmp:
        trainer = Trainer(cfg, RunDir(tmp), Placement.of(cfg))
        trainer.obs, trainer.priv = trainer.task.reset()
        steps = int(cfg.algo.num_steps)
        rows = []
        count, elapsed = timed(lambda k: rows.append(trainer._iteration(steps)), trainer.place.device, seconds,
                               WARMUP_ITERATIONS)  # fmt: skip
        timed_rows = rows[WARMUP_ITERATIONS:]
        samples = count * steps * n
        parts = {
            k: float(np.mean([r[k] for r in timed_rows])) for k in ("collect_s", "curriculum_s", "learn_s")
        }
        late = timed_rows[len(timed_rows) // 2 :]
        late_rate = len(late) * steps * n / sum(steps * n / r["steps_per_s"] for r in late)
        return {"env_steps_per_s": samples / elapsed, "s_per_iteration": elapsed / count, "iterations": count,
                "samples_per_iteration": steps * n, "late_env_steps_per_s": late_rate,
                "late_iterations": len(late), **parts}  # fmt: skip


def _usage(report: dict, n: int, substeps: int) -> dict:
    """Capacity use over the timed steps (WarpSim.check()), to size sim.nconmax / sim.njmax."""
    return {
        "peak_contacts": report["peak_contacts"],
        "peak_broadphase_pairs": report["peak_broadphase_pairs"],
        "peak_pairs_per_world": report["peak_broadphase_pairs"] / n,
        "naconmax": report["naconmax"],
        "peak_nefc": report["peak_nefc"],
        "njmax": report["njmax"],
        "iteration_capped_fraction": report["iteration_capped_substeps"] / max(1, substeps * n),
        "overflowed_worlds": report["worlds_contact_overflow"] + report["worlds_nefc_overflow"],
    }


# ----------------------------------------------------------------------------- driver


def run_column(name: str, fn: Callable[[], dict], console: Console, memory: PeakMemory | None = None) -> dict:
    start = time.perf_counter()
    if memory is not None:
        memory.reset()
    try:
        out = fn()
    except Exception as exc:  # report and carry on: one failure must not hide the others
        console.print(f"[red]{name} failed:[/red] {type(exc).__name__}: {exc}")
        out = {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(limit=8)}
    out["wall_s"] = time.perf_counter() - start
    if memory is not None:
        out.update(memory.read())
    gc.collect()
    if torch.cuda.is_available():
        torch.cuda.empty_cache()
    return out


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("overrides", nargs="*", help="config overrides, e.g. sim.iterations=4 sim.cone=pyramidal")
    p.add_argument("--n", type=lambda v: [int(x) for x in v.split(",")], nargs="+", default=[[4096, 8192]],
                   help="env counts, space- or comma-separated (default 4096 8192)")  # fmt: skip
    p.add_argument("--device", default="cuda", help="cuda (default), cuda:N or cpu (Warp's CPU device)")
    p.add_argument("--seconds", type=float, default=10.0, help="timed seconds per measurement")
    p.add_argument("--train-seconds", type=float, help="timed seconds of train (default --seconds)")
    p.add_argument("--raw-iterations", type=lambda v: [int(x) for x in v.split(",") if x], default=[4],
                   help="extra solver-iteration caps for the raw physics column (default 4; '' for none)")  # fmt: skip
    p.add_argument("--columns", type=lambda v: v.split(","), default=list(COLUMNS),
                   help=f"subset of {','.join(COLUMNS)}")  # fmt: skip
    p.add_argument("--json", type=pathlib.Path, help="also write the results here")
    args = p.parse_intermixed_args(argv)  # overrides before, between and after the options
    args.n = [n for group in args.n for n in group]
    # A wide table when the output is a log file (rich wraps at 80 columns there).
    console = Console(width=None if sys.stdout.isatty() else 150)
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        sys.exit("--device cuda: CUDA is not available (use --device cpu to check the script's logic)")

    started = time.perf_counter()
    # As the trainer does: on a CPU, torch's intra-op threads would fight the simulator's.
    torch.set_num_threads(int(config(args.n[0], args.device, args.overrides).torch_threads))
    memory = None
    if args.device.startswith("cuda"):
        try:
            memory = PeakMemory(torch.device(args.device))
        except (OSError, RuntimeError) as exc:  # the throughput figures do not need it
            console.print(f"[red]peak memory not measured:[/red] {exc}")
    device_name = torch.cuda.get_device_name(torch.device(args.device)) if args.device.startswith("cuda") else (
        platform.processor() or platform.machine())  # fmt: skip
    first = True
    rows: list[dict] = []
    result: dict = {}
    for n in args.n:
        cfg = config(n, args.device, args.overrides)
        row: dict = {"n": n}
        jobs: list[tuple[str, Callable[[], dict]]] = []
        if "raw" in args.columns:
            jobs.append(("raw", lambda cfg=cfg, n=n: raw_physics(cfg, n, args.seconds)))
            for it in args.raw_iterations:
                if it != int(cfg.sim.iterations):
                    jobs.append(
                        (f"raw_it{it}", lambda cfg=cfg, n=n, it=it: raw_physics(cfg, n, args.seconds, it))
                    )
        eager = lambda cfg, n, seconds: task_step(cfg, n, seconds, graph=False)  # noqa: E731
        for name, fn in (("act", actuator_law), ("sim", sim_step), ("task", task_step), ("task_eager", eager),
                         ("train", train_iterations)):  # fmt: skip
            if name in args.columns:
                secs = args.train_seconds if name == "train" and args.train_seconds else args.seconds
                jobs.append((name, lambda cfg=cfg, n=n, fn=fn, secs=secs: fn(cfg, n, secs)))
        for name, fn in jobs:
            console.print(f"n={n} {name} …")
            row[name] = run_column(name, fn, console, memory)
            if first and "error" not in row[name]:
                row[name]["includes_first_compile"] = True
                first = False
        rows.append(row)
        _print_table(console, rows, device_name, cfg)
        result = _result(args, argv, cfg, device_name, started, rows)
    return result


def _result(args, argv, cfg, device_name: str, started: float, rows: list[dict]) -> dict:
    """The JSON of the rows so far (written to ``--json`` at once)."""
    import mujoco_warp
    import warp

    result = {
        "benchmark": "sim_gpu",
        "device": args.device,
        "device_name": device_name,
        "argv": sys.argv[1:] if argv is None else argv,
        "sim": OmegaConf.to_container(cfg.sim),
        "versions": {
            "warp": warp.__version__,
            "mujoco_warp": mujoco_warp.__version__,
            "torch": torch.__version__,
        },
        "seconds_per_measurement": args.seconds,
        "total_s": time.perf_counter() - started,
        "rows": rows,
    }
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
    return result


def _fmt(cell: dict | None, key: str = "env_steps_per_s") -> str:
    if cell is None or "skipped" in cell:
        return "–"
    if "error" in cell:
        return "[red]error[/red]"
    return f"{cell[key]:,.0f}"


def _fmt_gib(cell: dict | None) -> str:
    if cell is None or "peak_gpu_bytes" not in cell:
        return "–"
    return f"{cell['peak_gpu_bytes'] / 2**30:.2f}"


def _fmt_ms(cell: dict | None) -> str:
    if cell is None or "skipped" in cell:
        return "–"
    return "[red]error[/red]" if "error" in cell else f"{cell['ms_per_step']:.3f}"


def _print_table(console: Console, rows: list[dict], device_name: str, cfg) -> None:
    s = cfg.sim
    title = (f"MuJoCo Warp on {device_name}: env steps/s (physics steps/s = × {s.decimation}); "
             f"{s.solver} {s.iterations} it / {s.ls_iterations} ls, {s.cone} cone")  # fmt: skip
    raw_extra = sorted({k for r in rows for k in r if k.startswith("raw_it")})
    table = Table(title=title)
    for col in ("envs", f"raw {s.iterations}it", *[f"raw {k[6:]}it" for k in raw_extra], "act ms", "sim", "task+π",
                "task/raw", "eager", "train", "late", "train/raw", "train GiB", "pairs", "nefc", "capped"):  # fmt: skip
        table.add_column(col, justify="right")
    for r in rows:
        raw, sim, task = r.get("raw"), r.get("sim"), r.get("task")
        ok = raw and task and "error" not in raw and "error" not in task
        ratio = f"{task['env_steps_per_s'] / raw['env_steps_per_s']:.2f}" if ok else "–"
        train = r.get("train")
        late = train.get("late_env_steps_per_s") if train and "error" not in train else None
        ok = raw and late and "error" not in raw
        train_ratio = f"{late / raw['env_steps_per_s']:.2f}" if ok else "–"
        usage = sim if sim and "error" not in sim else None
        table.add_row(
            str(r["n"]), _fmt(raw), *[_fmt(r.get(k)) for k in raw_extra], _fmt_ms(r.get("act")), _fmt(sim),
            _fmt(task), ratio,
            _fmt(r.get("task_eager")), _fmt(train), _fmt(train, "late_env_steps_per_s"), train_ratio, _fmt_gib(train),
            f"{usage['peak_broadphase_pairs']:,} / {usage['naconmax']:,}" if usage else "–",
            f"{usage['peak_nefc']} / {usage['njmax']}" if usage else "–",
            f"{100 * usage['iteration_capped_fraction']:.1f} %" if usage else "–",
        )  # fmt: skip
    console.print(table)
    console.print("raw: bare mujoco_warp physics at N solver iterations · act ms: the actuator's kernels "
                  "alone, ms a control step (network, dc_motor) · sim: WarpSim.step · task+π: task "
                  "and policy inference (one CUDA graph where the trainer records one) · eager: the same, op by "
                  "op · train: PPO iterations end to end (late: their second half; train/raw: late / raw; "
                  "GiB: its peak GPU memory, torch's + Warp's allocations) · "
                  "pairs: peak broadphase pairs / "
                  "contact capacity (all worlds) · nefc: peak constraint rows / njmax (one world) · capped: "
                  "substeps whose solver stopped at its iteration cap")  # fmt: skip


if __name__ == "__main__":
    main()
