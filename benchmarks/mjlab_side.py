"""mjlab beside ahc on one card (issue 37): mjlab's Go1 flat velocity task, measured the way
benchmarks/sim_gpu.py and benchmarks/time_to_walk.py measure ours.

Runs in mjlab's own environment, never ahc's (mjlab 1.6 pins mujoco 3.11, mujoco-warp 3.11 and
rsl-rl-lib 5.4.2): `pip install mjlab==1.6.0` into a venv of its own, or on a size-limited host
benchmarks/device/mjlab.sh. Columns per env count, each timed for --seconds after warm-up:

- ``raw``: the task's physics alone, mjlab's ``Simulation.step`` (its captured CUDA graph)
  decimation times a control step;
- ``env``: ``ManagerBasedRlEnv.step`` with zero actions (observations, rewards, terminations,
  resets, commands: mjlab's own env.step figure);
- ``train``: rsl_rl's PPO (mjlab's runner and the task's PPO settings) for --iterations, env
  steps/s from each iteration's end; ``late``: its second half alone; ``train/raw``.

Env steps/s = envs × control steps / s. Then, at --walk-n envs, time to a walking Go1: train for
--walk-seconds, keep the policy every --every iterations with its wall-clock, and evaluate those
in order with time_to_walk.py's criterion (a constant 1 m/s command from a standing start, v_x
RMSE over 5 s after 3 s under --rmse among the trials that did not fall, falls under --falls).

    python benchmarks/mjlab_side.py --n 4096 8192 --json runs/bench/mjlab.json
    python benchmarks/mjlab_side.py --device cpu --n 16 --seconds 2 --iterations 2 --walk-seconds 20
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import torch

TASK = "Mjlab-Velocity-Flat-Unitree-Go1"


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def _timed(fn, device: str, seconds: float, warmup: int) -> tuple[int, float]:
    """Calls of ``fn`` and the seconds they took, after ``warmup`` calls out of timing."""
    for _ in range(warmup):
        fn()
    _sync(device)
    t0, k = time.perf_counter(), 0
    while True:
        fn()
        k += 1
        if k % 10 == 0:
            _sync(device)
            if time.perf_counter() - t0 >= seconds:
                return k, time.perf_counter() - t0


def build(n: int, device: str, play: bool = False):
    from mjlab.envs import ManagerBasedRlEnv
    from mjlab.rl import RslRlVecEnvWrapper
    from mjlab.tasks.registry import load_env_cfg, load_rl_cfg

    cfg = load_env_cfg(TASK, play=play)
    cfg.scene.num_envs = n
    env = ManagerBasedRlEnv(cfg=cfg, device=device)
    rl = load_rl_cfg(TASK)
    return env, RslRlVecEnvWrapper(env, clip_actions=rl.clip_actions), rl


def runner_for(wrapped, rl, device: str, log_dir: str):
    from dataclasses import asdict

    from mjlab.rl import MjlabOnPolicyRunner
    from mjlab.tasks.registry import load_runner_cls

    cfg = asdict(rl)
    cfg["logger"] = "tensorboard"  # the default, wandb, needs an account and a network
    return (load_runner_cls(TASK) or MjlabOnPolicyRunner)(wrapped, cfg, log_dir, device)


class IterationClock:
    """Wraps the algorithm's update: the wall-clock at each iteration's end, and every ``every``
    iterations a copy of the policy's weights (for time to walk), without changing the loop."""

    def __init__(self, runner, device: str, every: int = 0):
        self.times: list[float] = []
        self.snapshots: list[tuple[int, float, dict]] = []
        self._update, self._runner, self._device, self._every = runner.alg.update, runner, device, every
        runner.alg.update = self

    def __call__(self, *a, **k):
        out = self._update(*a, **k)
        _sync(self._device)
        self.times.append(time.perf_counter())
        it = len(self.times)
        if self._every and it % self._every == 0:
            sd = self._runner.alg.get_policy().state_dict()
            self.snapshots.append((it, self.times[-1], {n: v.detach().clone() for n, v in sd.items()}))
        return out


def throughput(n: int, args) -> dict:
    env, wrapped, rl = build(n, args.device)
    out: dict = {"n": n, "decimation": env.cfg.decimation, "steps_per_iteration": rl.num_steps_per_env}

    def raw():
        for _ in range(env.cfg.decimation):
            env.sim.step()

    k, s = _timed(raw, args.device, args.seconds, warmup=20)
    out["raw"] = n * k / s
    zeros = torch.zeros(n, wrapped.num_actions, device=args.device)
    env.reset()
    k, s = _timed(lambda: env.step(zeros), args.device, args.seconds, warmup=20)
    out["env"] = n * k / s
    runner = runner_for(wrapped, rl, args.device, f"{args.log_root}/n{n}")
    clock = IterationClock(runner, args.device)
    t0 = time.perf_counter()
    runner.learn(num_learning_iterations=args.iterations, init_at_random_ep_len=True)
    ts = [t0, *clock.times]
    per = n * rl.num_steps_per_env
    half = len(ts) // 2
    out["train"] = per * (len(ts) - 1) / (ts[-1] - ts[0])
    out["late"] = per * (len(ts) - 1 - half) / (ts[-1] - ts[half]) if len(ts) - 1 > half else math.nan
    out["first_iteration_s"] = ts[1] - ts[0]
    out["train_over_raw"] = out["late"] / out["raw"]
    env.close()
    return out


def walks(wrapped, policy, device: str) -> tuple[float, float]:
    """(v_x RMSE among the trials that stood, fall share) of one policy at 1 m/s, 0 kg."""
    env = wrapped.unwrapped
    obs, _ = wrapped.reset()
    dt = env.step_dt
    settle, measure = round(3.0 / dt), round(5.0 / dt)
    fell = torch.zeros(env.num_envs, dtype=torch.bool, device=device)
    sq = torch.zeros(env.num_envs, device=device)
    with torch.inference_mode():
        for t in range(settle + measure):
            obs, _, dones, extras = wrapped.step(policy(obs))
            fell |= dones.bool() & ~extras.get("time_outs", torch.zeros_like(dones)).bool()
            if t >= settle:
                cmd = env.command_manager.get_command("twist")
                assert torch.allclose(cmd, torch.tensor([1.0, 0.0, 0.0], device=device).expand_as(cmd))
                vx = env.scene["robot"].data.root_link_lin_vel_b[:, 0]
                sq += (vx - 1.0) ** 2
    stood = ~fell
    rmse = float((sq[stood] / measure).sqrt().mean()) if stood.any() else math.inf
    return rmse, float(fell.float().mean())


def eval_env(args):
    from mjlab.envs import ManagerBasedRlEnv
    from mjlab.rl import RslRlVecEnvWrapper
    from mjlab.tasks.registry import load_env_cfg, load_rl_cfg
    from mjlab.tasks.velocity.mdp import UniformVelocityCommandCfg

    cfg = load_env_cfg(TASK, play=True)  # mjlab's play mode: no pushes, noise or curriculum
    cfg.scene.num_envs = args.trials
    twist = cfg.commands["twist"]
    assert isinstance(twist, UniformVelocityCommandCfg)
    twist.ranges.lin_vel_x, twist.ranges.lin_vel_y, twist.ranges.ang_vel_z = (
        (1.0, 1.0),
        (0.0, 0.0),
        (0.0, 0.0),
    )
    twist.heading_command, twist.rel_standing_envs, twist.rel_heading_envs = False, 0.0, 0.0
    twist.ranges.heading = None
    if hasattr(twist, "rel_forward_envs"):
        twist.rel_forward_envs = 0.0
    env = ManagerBasedRlEnv(cfg=cfg, device=args.device)
    return RslRlVecEnvWrapper(env, clip_actions=load_rl_cfg(TASK).clip_actions)


def time_to_walk(args, start: float) -> dict:
    env, wrapped, rl = build(args.walk_n, args.device)
    runner = runner_for(wrapped, rl, args.device, f"{args.log_root}/walk")
    clock = IterationClock(runner, args.device, every=args.every)
    t0 = time.perf_counter()
    # rsl_rl has no time limit: an iteration count from the first iterations' pace would do, but
    # one budget in iterations is simpler to read back; --walk-iterations bounds it.
    runner.learn(num_learning_iterations=args.walk_iterations, init_at_random_ep_len=True)
    env.close()
    ev = eval_env(args)
    policy = runner.get_inference_policy(args.device)  # training is over: its weights are replaced
    out: dict = {
        "n": args.walk_n,
        "every": args.every,
        "first_iteration_s": clock.times[0] - t0,
        "checks": [],
    }
    for it, at, sd in clock.snapshots:
        with torch.inference_mode():  # the normaliser's buffers were made in the rollout's mode
            policy.load_state_dict(sd)
        rmse, falls = walks(ev, policy, args.device)
        out["checks"].append({"iteration": it, "train_s": at - t0, "rmse": rmse, "falls": falls})
        print(
            f"walk: iteration {it}, {at - t0:.1f} s of training: rmse {rmse:.3f}, falls {falls:.2f}",
            flush=True,
        )
        if rmse < args.rmse and falls < args.falls:
            out.update(walked_at=it, train_s=at - t0, from_start_s=at - start)
            break
    return out


def main() -> int:
    start = time.perf_counter()
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, nargs="+", default=[4096, 8192])
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--iterations", type=int, default=60)
    p.add_argument("--walk-n", type=int, default=4096, help="mjlab's Go1 default env count")
    p.add_argument("--walk-iterations", type=int, default=0, help="0: no time-to-walk run")
    p.add_argument("--every", type=int, default=20)
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--rmse", type=float, default=0.15)
    p.add_argument("--falls", type=float, default=0.05)
    p.add_argument("--log-root", default="/tmp/mjlab_side")
    p.add_argument("--json")
    args = p.parse_args()
    if not args.device.startswith("cuda"):
        os.environ["CUDA_VISIBLE_DEVICES"] = ""
    from importlib.metadata import version

    res: dict = {
        d: version(d) for d in ("mjlab", "mujoco", "mujoco-warp", "warp-lang", "rsl-rl-lib", "torch")
    }
    res.update(task=TASK, device=args.device)
    if args.device.startswith("cuda"):
        res["card"] = torch.cuda.get_device_name(0)
    for n in args.n:
        try:
            res[str(n)] = throughput(n, args)
        except Exception as e:  # one env count's failure leaves the others' figures
            res[str(n)] = {"error": f"{type(e).__name__}: {e}"}
        print(json.dumps({str(n): res[str(n)]}), flush=True)
    if args.walk_iterations:
        res["walk"] = time_to_walk(args, start)
    text = json.dumps(res, indent=1)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
