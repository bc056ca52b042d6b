"""MuJoCo CPU throughput (docs/benchmarks.md): env steps/s with the policy in the loop against bare physics.

Two columns per env count, measured in the same run: ``bare`` is ``mujoco.rollout`` on the
project's Go2 with per-env model copies, the same controls layout and sensors as
:class:`ahc.envs.sim.mujoco_cpu.MujocoCpuSim`, but no torch, no resets, no task; ``env`` is the
full :class:`ahc.envs.task.VelocityTask` step (rewards, gate, curricula, resets) plus the policy
(the full-size adaptation module and actor on the H-step history, i.e. what is deployed:
``PPO.policy_inference()`` plus the Gaussian noise of training). The ratio env/bare is the CPU
target's figure (≥ 0.6 at N = 1024, docs/benchmarks.md). Training adds the critic's forward
pass and the update on top.

    python benchmarks/sim_cpu.py                       # N = 256, 1024, 4096
    python benchmarks/sim_cpu.py --n 256,1024 --seconds 5 --json bench.json
    python benchmarks/sim_cpu.py robot=go2_menagerie sim.threads=1
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import pathlib
import platform
import time
from collections.abc import Callable

import mujoco
import numpy as np
from mujoco import rollout
from omegaconf import DictConfig, OmegaConf
from rich.console import Console
from rich.table import Table

from ahc.envs.robots import RobotModel, box_inertia, build_robot
from ahc.envs.sim.mujoco_cpu import resolve_threads

CONF = pathlib.Path(__file__).resolve().parents[1] / "conf"
# A payload mid-way through the curriculum's range, so contacts carry a realistic load.
BENCH_PAYLOAD_KG = 8.0
# Joint-target wiggle (rad) around the default pose: the feet make and break contact as in
# walking, without the robot falling over.
WIGGLE_RAD = 0.15
WARMUP_STEPS = 10


def bare_rollout_steps_per_s(
    robot: RobotModel, sim_cfg: DictConfig, n: int, seconds: float
) -> dict[str, float]:
    """Physics and control steps per second of ``n`` envs under ``mujoco.rollout``, nothing else."""
    template = copy.copy(robot.model)
    template.opt.timestep = float(sim_cfg.dt)
    pid = robot.payload_body_id
    template.body_mass[pid] = BENCH_PAYLOAD_KG
    template.body_inertia[pid] = box_inertia(BENCH_PAYLOAD_KG, robot.payload_half_size)
    mujoco.mj_setConst(template, mujoco.MjData(template))
    models = [copy.copy(template) for _ in range(n)]
    nthread = resolve_threads(int(sim_cfg.threads))
    datas = [mujoco.MjData(template) for _ in range(nthread)]
    dec = int(sim_cfg.decimation)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS.value

    d = datas[0]
    d.qpos[:] = robot.default_qpos
    mujoco.mj_forward(template, d)
    state0 = np.empty((n, mujoco.mj_stateSize(template, full)))
    mujoco.mj_getState(template, d, state0[0], full)
    state0[:] = state0[0]
    state = np.empty((n, dec, state0.shape[1]))
    sensordata = np.empty((n, dec, template.nsensordata))
    ctrl = np.empty((n, dec, template.nu))
    phase = np.random.default_rng(0).uniform(0, 2 * np.pi, (n, 1, template.nu))

    def control_step(k: int) -> None:
        ctrl[:] = robot.default_joint_pos + WIGGLE_RAD * np.sin(phase + 0.5 * k)
        pool.rollout(
            models, datas, state0, ctrl, control_spec=mujoco.mjtState.mjSTATE_CTRL.value,
            skip_checks=True, nstep=dec, state=state, sensordata=sensordata,
        )  # fmt: skip
        np.copyto(state0, state[:, -1])

    with rollout.Rollout(nthread=nthread if nthread > 1 else 0) as pool:
        for k in range(WARMUP_STEPS):
            control_step(k)
        steps, start = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - start) < seconds:
            control_step(WARMUP_STEPS + steps)
            steps += 1
    control = steps * n / elapsed
    return {"control_steps_per_s": control, "physics_steps_per_s": control * dec, "threads": nthread}


def env_steps_per_s(cfg: DictConfig, n: int, seconds: float) -> dict[str, float]:
    """Control steps per second of the task with the policy in the loop (no learning)."""
    import torch

    from ahc.curriculum.factory import build_curricula
    from ahc.envs.sim import make_simulator
    from ahc.envs.task import VelocityTask
    from ahc.rl.ppo import PPO

    torch.set_num_threads(int(cfg.torch_threads))
    sim = make_simulator(cfg, n, "cpu")
    velocity, payload, gate = build_curricula(cfg, num_envs=n, device="cpu")
    task = VelocityTask(cfg, sim, velocity, payload, gate, seed=0)
    ppo = PPO(cfg.algo, task.num_obs, task.num_priv, task.num_actions, n, "cpu", seed=0)
    policy = ppo.policy_inference()
    std = ppo.ac.actor.std.detach()
    obs, _ = task.reset()

    def control_step(obs):
        action = policy(obs)
        return task.step(action + std * torch.randn_like(action)).obs

    with torch.inference_mode():
        for _ in range(WARMUP_STEPS):
            obs = control_step(obs)
        steps, start = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - start) < seconds:
            obs = control_step(obs)
            steps += 1
    sim.close()
    return {"control_steps_per_s": steps * n / elapsed, "history": int(cfg.env.history)}


COLUMNS: dict[str, Callable[[RobotModel, DictConfig, int, float], dict[str, float]]] = {
    "bare": bare_rollout_steps_per_s,
}


def load_cfg(overrides: list[str]) -> DictConfig:
    """The composed config (Hydra overrides: robot=…, sim.threads=1, env.history=5, …)."""
    from ahc.config import compose

    return compose(overrides)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("overrides", nargs="*", help="robot=…, sim=…, or dotted keys (sim.threads=1)")
    parser.add_argument(
        "--n",
        type=lambda v: [int(x) for x in v.split(",")],
        default=[256, 1024, 4096],
        help="env counts, 256,1024",
    )
    parser.add_argument("--seconds", type=float, default=5.0, help="timed seconds per row")
    parser.add_argument("--json", type=pathlib.Path, help="also write the results here")
    parser.add_argument("--bare-only", action="store_true", help="skip the env-with-policy column")
    args = parser.parse_args(argv)

    cfg = load_cfg(args.overrides)
    robot = build_robot(cfg.robot, cfg.sim)
    rows = []
    for n in args.n:
        row = {"n": n}
        for name, fn in COLUMNS.items():
            row.update(
                {
                    f"{name}_{k}" if k != "threads" else k: v
                    for k, v in fn(robot, cfg.sim, n, args.seconds).items()
                }
            )
        if not args.bare_only:
            row.update({f"env_{k}": v for k, v in env_steps_per_s(cfg, n, args.seconds).items()})
            row["ratio"] = row["env_control_steps_per_s"] / row["bare_control_steps_per_s"]
        rows.append(row)

    table = Table(title=f"MuJoCo CPU, {cfg.robot.name}, dt={cfg.sim.dt} s × {cfg.sim.decimation}")
    cols = ("envs", "threads", "bare physics steps/s", "bare control steps/s", "env+policy steps/s", "ratio")
    for col in cols:
        table.add_column(col, justify="right")
    for row in rows:
        env = row.get("env_control_steps_per_s")
        table.add_row(
            str(row["n"]), str(row["threads"]),
            f"{row['bare_physics_steps_per_s']:,.0f}", f"{row['bare_control_steps_per_s']:,.0f}",
            "-" if env is None else f"{env:,.0f}", "-" if env is None else f"{row['ratio']:.2f}",
        )  # fmt: skip
    Console().print(table)

    result = {
        "robot": cfg.robot.name,
        "sim": OmegaConf.to_container(cfg.sim),
        "mujoco": mujoco.__version__,
        "machine": platform.processor() or platform.machine(),
        "cores": resolve_threads(0),
        # Other processes on the same cores skew the numbers: record how busy the machine was.
        "loadavg_1min_after": os.getloadavg()[0],
        "rows": rows,
    }
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
