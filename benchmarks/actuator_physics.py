"""What each actuator does to the physics under a fresh policy's random targets (CPU MuJoCo).

Per actuator: ``--envs`` single MjData runs of ``--steps`` physics steps, targets = default pose
+ action scale × N(0, 1) redrawn every control step (a fresh Gaussian policy), the torque law
of ahc.envs.actuators; the mean contacts, constraint rows and Newton iterations a step and the
trunk height at the end. A weaker actuator lets the trunk sag, and sagging is more contact,
hence more solver work per step: part of what an actuator costs on a GPU is this, not its law.

python benchmarks/actuator_physics.py [--network PATH] [--envs 16] [--steps 400]
"""

from __future__ import annotations

import argparse
import pathlib

import mujoco
import numpy as np
import torch

from ahc.config import compose
from ahc.envs.actuators import ActuatorState
from ahc.envs.sim import build_actuated_robot

ROOT = pathlib.Path(__file__).resolve().parents[1]
DEFAULT_NET = ROOT.parent / "shared" / "actuator_nets" / "unitree_go1.pt"


def probe(cfg, envs: int, steps: int, seed: int = 0) -> dict:
    robot, act = build_actuated_robot(cfg)
    m = robot.model
    m.opt.timestep = float(cfg.sim.dt)
    dec = int(cfg.sim.decimation)
    scale = np.full(12, float(cfg.env.action.scale))
    scale[0::3] *= float(cfg.env.action.hip_scale_factor)
    rng = np.random.default_rng(seed)
    rows, iters, contacts, heights = [], [], [], []
    one, ones = torch.ones(1, dtype=torch.float64), torch.ones(1, 12, dtype=torch.float64)
    for _ in range(envs):
        d = mujoco.MjData(m)
        d.qpos[:] = robot.default_qpos
        mujoco.mj_forward(m, d)
        law = ActuatorState(act, 1, robot.default_joint_pos) if act.applies_torque else None
        if law is not None:
            law.reset(
                torch.tensor([0]), torch.tensor(d.qpos[7:])[None], torch.tensor(d.qvel[6:])[None], 0 * ones
            )
        for t in range(steps):
            if t % dec == 0:
                target = robot.default_joint_pos + scale * rng.standard_normal(12)
            if law is None:
                d.ctrl[:] = target
            else:
                q, qd = torch.tensor(d.qpos[7:])[None], torch.tensor(d.qvel[6:])[None]
                d.ctrl[:] = law.torque(q, qd, torch.tensor(target)[None], 0 * ones, ones, one, one).numpy()[0]
            mujoco.mj_step(m, d)
            rows.append(d.nefc)
            iters.append(d.solver_niter[0])
            contacts.append(d.ncon)
        heights.append(d.qpos[2])
    return {"contacts": float(np.mean(contacts)), "rows": float(np.mean(rows)),
            "newton_iterations": float(np.mean(iters)), "height_end_m": float(np.mean(heights))}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--network", type=pathlib.Path, default=DEFAULT_NET)
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=400)
    args = parser.parse_args()
    torch.set_num_threads(1)
    models = {"ideal_pd": [], "dc_motor": ["actuator=dc_motor"]}
    if args.network.is_file():
        models["network"] = ["actuator=network", f"actuator.path={args.network}"]
    print("| actuator | contacts | constraint rows | Newton iterations | trunk height at the end (m) |")
    print("|---|---:|---:|---:|---:|")
    for name, ov in models.items():
        r = probe(compose(ov), args.envs, args.steps)
        print(
            f"| {name} | {r['contacts']:.2f} | {r['rows']:.1f} | {r['newton_iterations']:.2f} | {r['height_end_m']:.3f} |"
        )


if __name__ == "__main__":
    main()
