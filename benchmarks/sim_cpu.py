"""Bare MuJoCo CPU physics throughput: ``mujoco.rollout`` on the project's Go2, no task logic.

The reference for SPEC §8's ratio (env steps/s with the policy in the loop / bare physics steps/s
of the same model, timestep, decimation and threads). Each row times one control step =
``decimation`` physics steps for N envs, with per-env model copies, the same controls layout
and sensors as :class:`ahc.envs.sim.mujoco_cpu.MujocoCpuSim`, but no torch, no resets, no
task. Columns are functions of (robot, sim_cfg, n, seconds), so more can be added beside
:func:`bare_rollout_steps_per_s`.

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


COLUMNS: dict[str, Callable[[RobotModel, DictConfig, int, float], dict[str, float]]] = {
    "bare": bare_rollout_steps_per_s,
}


def load_cfg(overrides: list[str]) -> DictConfig:
    """conf/robot + conf/sim (robot=…, sim=… pick the files; other overrides are dotted keys)."""
    picks = {"robot": "go2", "sim": "mujoco"}
    dotted = []
    for o in overrides:
        key, _, value = o.partition("=")
        if key in picks:
            picks[key] = value
        else:
            dotted.append(o)
    cfg = OmegaConf.create({g: OmegaConf.load(CONF / g / f"{name}.yaml") for g, name in picks.items()})
    return OmegaConf.merge(cfg, OmegaConf.from_dotlist(dotted))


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
        rows.append(row)

    table = Table(title=f"MuJoCo CPU, {cfg.robot.name}, dt={cfg.sim.dt} s × {cfg.sim.decimation}")
    for col in ("envs", "threads", "physics steps/s", "control steps/s"):
        table.add_column(col, justify="right")
    for row in rows:
        table.add_row(
            str(row["n"]), str(row["threads"]),
            f"{row['bare_physics_steps_per_s']:,.0f}", f"{row['bare_control_steps_per_s']:,.0f}",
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
