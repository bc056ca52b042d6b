"""Quasi-static torque budget of the Go2 trotting with a payload, against each actuator model.

At the default stance (conf/robot: thigh 0.8, calf −1.5 rad) a trot carries the weight on one
diagonal pair of feet: each stance foot pushes up with half of (robot + payload) · g, and the
joint torques that hold it are τ = Jᵀ F (MuJoCo's foot Jacobian). Beside them, what each actuator
can give a joint at rest and at speed: ideal_pd the torque limits, dc_motor its envelope, network
its output for a saturating steady error (the file is read from ../shared/actuator_nets or
--network). A hypothesis about where a trot runs out of torque, not a target.

python benchmarks/torque_budget.py [--network PATH] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import pathlib

import mujoco
import numpy as np
import torch

from ahc.config import compose
from ahc.envs.actuator_network import HISTORY, load_network
from ahc.envs.actuators import envelope, network_forward
from ahc.envs.robots import build_robot

ROOT = pathlib.Path(__file__).resolve().parents[1]
DEFAULT_NET = ROOT.parent / "shared" / "actuator_nets" / "unitree_go1.pt"
PAYLOADS = (0, 4, 8, 12, 16, 18, 20, 21, 22, 24, 26, 30)
PARTS = ("hip", "thigh", "calf")
DIAGONAL = (0, 3)  # FL and RR: one trot pair (FR + RL is its mirror image)


def stance_torques(robot, payload_kg: float) -> np.ndarray:
    """(2, 3) joint torques (hip, thigh, calf) of the two stance legs holding the weight."""
    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[:] = robot.default_qpos
    mujoco.mj_forward(m, d)
    weight = (robot.robot_mass + payload_kg) * float(-m.opt.gravity[2])
    jac = np.zeros((3, m.nv))
    out = []
    for leg in DIAGONAL:
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, robot.foot_site_names[leg])
        mujoco.mj_jacSite(m, d, jac, None, sid)
        # The ground pushes the foot up; the joints hold it: their torques balance Jᵀ F.
        tau = -jac[:, 6:].T @ np.array([0.0, 0.0, weight / 2])
        out.append(tau[3 * leg : 3 * leg + 3])
    return np.array(out)


def available(robot, net_path) -> dict[str, dict[str, float]]:
    """Per model, the torque (N·m) a joint of each part can give at rest, and driving (torque and
    joint speed of one sign) at half its no-load speed."""
    limits = np.array([float(robot.torque_limits[i]) for i in range(3)])
    vmax = np.array([float(robot.joint_vel_limits[i]) for i in range(3)])
    out = {"ideal_pd": {f"{p}@0": limits[i] for i, p in enumerate(PARTS)}}
    out["ideal_pd"].update({f"{p}@half": limits[i] for i, p in enumerate(PARTS)})
    _, hi = envelope(torch.tensor(vmax / 2), torch.tensor(limits), torch.tensor(vmax))
    out["dc_motor"] = {f"{p}@0": limits[i] for i, p in enumerate(PARTS)}
    out["dc_motor"].update({f"{p}@half": float(hi[i]) for i, p in enumerate(PARTS)})
    if net_path is not None and pathlib.Path(net_path).is_file():
        net = load_network(net_path)
        span = float(np.max(robot.joint_range[:, 1] - robot.joint_range[:, 0]))
        rows = []
        for v in (0.0, *vmax / 2):
            rows.append([-span] * HISTORY + [v] * HISTORY)  # a target far ahead of a joint moving to it
        x = torch.tensor(rows, dtype=torch.float64)
        tau = network_forward(net, x).numpy()
        out["network"] = {f"{p}@0": min(float(tau[0]), limits[i]) for i, p in enumerate(PARTS)}
        out["network"].update({f"{p}@half": min(float(tau[1 + i]), limits[i]) for i, p in enumerate(PARTS)})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--network", type=pathlib.Path, default=DEFAULT_NET)
    parser.add_argument("--json", type=pathlib.Path, default=None)
    args = parser.parse_args()
    cfg = compose([])
    robot = build_robot(cfg.robot, cfg.sim)
    avail = available(robot, args.network)
    rows = []
    for p in PAYLOADS:
        tau = np.abs(stance_torques(robot, p)).mean(axis=0)
        rows.append({"payload_kg": p, **{f"{part}_Nm": float(tau[i]) for i, part in enumerate(PARTS)}})
    print(f"Go2 ({robot.robot_mass:.1f} kg) trotting at its default stance: mean stance-leg torque (N·m)")
    print("| payload (kg) | hip | thigh | knee (calf) |")
    print("|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['payload_kg']} | {r['hip_Nm']:.1f} | {r['thigh_Nm']:.1f} | {r['calf_Nm']:.1f} |")
    print("\nWhat each actuator gives a joint (N·m), at rest / driving at half its no-load speed, and the "
          "payload at which the stance knee needs more than it gives at rest:")  # fmt: skip
    print("| actuator | hip | thigh | knee | knee runs out at |")
    print("|---|---:|---:|---:|---:|")
    knee = np.array([r["calf_Nm"] for r in rows])
    crossing = {}
    for name, a in avail.items():
        k0 = a["calf@0"]
        over = np.flatnonzero(knee > k0)
        # Linear between the grid's payloads; "> 30 kg" when the grid never runs out.
        if over.size == 0:
            at = None
        else:
            i = int(over[0])
            at = (
                float(PAYLOADS[i])
                if i == 0
                else float(np.interp(k0, knee[i - 1 : i + 1], PAYLOADS[i - 1 : i + 1]))
            )
        crossing[name] = at
        cells = [f"{a[f'{p}@0']:.1f} / {a[f'{p}@half']:.1f}" for p in PARTS]
        print(f"| {name} | {' | '.join(cells)} | {'> 30 kg' if at is None else f'{at:.1f} kg'} |")
    if "network" not in avail:
        print(f"(network: no file at {args.network}; pass --network PATH)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps({"stance": rows, "available": avail, "knee_runs_out_kg": crossing}, indent=1)
        )


if __name__ == "__main__":
    main()
