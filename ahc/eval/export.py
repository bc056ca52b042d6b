"""``ahc export RUN``: the policy as a self-contained file for the real Go2, and what drives it.

RUN/export/
  policy.pt     TorchScript: raw history (B, H·D) → action mean (B, 12); observation
                normalisation, adaptation module and actor inside (no ahc needed to run it)
  policy.onnx   the same graph in ONNX (when the ``onnx`` package is installed)
  deploy.json   observation layout and scales, history length and order, joint order, default
                pose, action scale and clip, PD gains, torque limits, control rate, commands

Each file is reloaded and compared with the in-process policy on random histories before the
command reports it written.
"""

from __future__ import annotations

import copy
import importlib
import json
import logging
import os
import pathlib
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import torch
from omegaconf import DictConfig, OmegaConf
from torch import nn

from ahc import preflight
from ahc.envs.actuators import actuator_cfg
from ahc.envs.observations import BEHAVIOUR_KEYS, LAYOUT, OBS_DIM, PRIVILEGED_KEYS, ObservationBuilder
from ahc.envs.robots import build_robot
from ahc.errors import AhcError, ConfigError, brief
from ahc.eval.config import expand_aliases, run_config
from ahc.eval.files import atomic_write
from ahc.eval.policy import policy_modules
from ahc.rl.networks import unaligned
from ahc.rundir import RunDir, own, owns_runs

log = logging.getLogger("ahc.export")

POLICY_PT, POLICY_ONNX, DEPLOY_JSON = "policy.pt", "policy.onnx", "deploy.json"
INPUT, OUTPUT = "history", "action"


class DeployPolicy(nn.Module):
    """history (B, H·D), raw, oldest step first → action mean (B, 12).

    ``clamp((x − mean) · 1/(std + eps), ±clip)`` (the run's frozen normaliser, its reciprocal
    precomputed) → adaptation module → ẑ_p → actor on [normalised history, ẑ_p]: the
    deterministic policy that training's :class:`~ahc.rl.networks.PolicyInference` computes.
    """

    if TYPE_CHECKING:  # buffers registered in __init__ (TorchScript cannot read these annotations)
        obs_mean: torch.Tensor
        obs_inv_std: torch.Tensor

    def __init__(self, ac):
        super().__init__()
        norm = ac.obs_norm
        dim = int(norm.dim)
        if norm.enabled:
            mean = norm.mean.detach().float().clone()
            inv_std = 1.0 / (norm.std.detach().float() + float(norm.eps))
            clip = float(norm.clip)
        else:
            # Identity: a clamp at the float32 range leaves every finite input as it is.
            mean, inv_std, clip = torch.zeros(dim), torch.ones(dim), float(torch.finfo(torch.float32).max)
        self.register_buffer("obs_mean", mean.cpu())
        self.register_buffer("obs_inv_std", inv_std.cpu())
        self.clip = clip
        self.adaptation = unaligned(ac.adaptation.net)
        self.actor = unaligned(ac.actor.net)

    def forward(self, history: torch.Tensor) -> torch.Tensor:
        h = ((history - self.obs_mean) * self.obs_inv_std).clamp(-self.clip, self.clip)
        z_hat = self.adaptation(h)
        return self.actor(torch.cat([h, z_hat], dim=-1))


@owns_runs
def export_run(run_dir: str | os.PathLike, overrides: Sequence[str] = (), *, console=None) -> dict:
    """Write RUN/export/; returns {"files": [...], "notes": [...], "iteration": N}."""
    bad = [o for o in expand_aliases(overrides) if not o.startswith("eval.checkpoint=")]
    if bad:
        raise ConfigError(f"{bad[0]}: ahc export takes only checkpoint=latest|policy|N|file")
    run = RunDir(run_dir)
    cfg = run_config(run, overrides)
    preflight.writable(run.root / "export", str(run.root / "export"))
    name = str(cfg.eval.checkpoint)
    own(run.root, "ahc export")  # one writer of the run folder, before its checkpoint is read
    ac, iteration, _ = policy_modules(run, cfg, torch.device("cpu"))

    if console is None:
        from rich.console import Console

        console = Console()
    xcfg = cfg.eval.export
    out = run.root / "export"
    out.mkdir(parents=True, exist_ok=True)
    reference = ac.policy_inference().eval()
    module = DeployPolicy(ac).eval()
    obs_dim = int(ac.obs_dim)
    gen = torch.Generator().manual_seed(int(cfg.eval.seed))
    # Random histories spread past the normaliser's clip, so the clamp is exercised too.
    spread = 2.0 * float(cfg.algo.normalization.clip)
    norm = reference.obs_norm
    # get_buffer: the buffers typed as tensors (attribute access reads as Tensor | Module).
    std = norm.get_buffer("std").detach() + float(norm.eps)
    mean = norm.get_buffer("mean").detach()
    probe = mean + spread * std * torch.randn(int(xcfg.check_samples), obs_dim, generator=gen)
    with torch.no_grad():
        expected = reference(probe)
    tol = float(xcfg.check_tolerance)
    files, notes = [], []

    scripted = torch.jit.script(module)
    atomic_write(out / POLICY_PT, lambda p: torch.jit.save(scripted, str(p)))
    _check(POLICY_PT, torch.jit.load(str(out / POLICY_PT))(probe), expected, tol)
    files.append(out / POLICY_PT)

    onnx_note = export_onnx(module, out / POLICY_ONNX, obs_dim, int(xcfg.onnx_opset), probe, expected, tol)
    if onnx_note:
        notes.append(onnx_note)
    else:
        files.append(out / POLICY_ONNX)

    deploy = deploy_info(cfg, obs_dim, iteration, name, run.root)
    deploy["policy"]["files"] = [p.name for p in files]
    atomic_write(out / DEPLOY_JSON, lambda p: p.write_text(json.dumps(deploy, indent=2) + "\n"))
    files.append(out / DEPLOY_JSON)

    from rich.markup import escape

    # Paths and notes are text, not markup: `pip install -e ".[export]"` keeps its brackets.
    console.print(
        f"[bold]ahc export[/bold] {escape(str(run.root))}  checkpoint {escape(name)} (iteration {iteration})",
        soft_wrap=True,
    )
    for p in files:
        console.print(f"wrote {p}", soft_wrap=True, markup=False)
    for n in notes:
        console.print(f"note: {n}", soft_wrap=True, markup=False)
    return {"files": [str(p) for p in files], "notes": notes, "iteration": iteration}


def export_onnx(
    module: nn.Module,
    path: pathlib.Path,
    obs_dim: int,
    opset: int,
    probe: torch.Tensor,
    expected: torch.Tensor,
    tol: float,
) -> str | None:
    """Write ``path`` (batch size dynamic); a note instead when ONNX export is not available."""
    onnx = _optional("onnx")
    if onnx is None:
        return 'policy.onnx skipped: the onnx package is not installed (pip install -e ".[export]")'
    example = torch.zeros(1, obs_dim)
    # torch's default (dynamo) exporter needs onnxscript; without it, the TorchScript-based one.
    dynamo = _optional("onnxscript") is not None

    if dynamo:
        exporter: dict[str, Any] = dict(dynamic_shapes={INPUT: {0: torch.export.Dim("batch")}}, dynamo=True,
                        external_data=False, verbose=False)  # fmt: skip
    else:  # onnx without onnxscript: the TorchScript-based exporter still works
        exporter = dict(dynamic_axes={INPUT: {0: "batch"}, OUTPUT: {0: "batch"}}, dynamo=False)

    def write(p: pathlib.Path) -> None:
        with warnings.catch_warnings(), _quiet_onnx_logs():
            warnings.simplefilter("ignore")
            torch.onnx.export(
                module, (example,), str(p), input_names=[INPUT], output_names=[OUTPUT],
                opset_version=opset, **exporter,
            )  # fmt: skip

    try:
        atomic_write(path, write)
    except Exception as exc:  # the exporters raise many types; the TorchScript file stands
        return f"policy.onnx skipped: ONNX export failed ({brief(exc)})"
    onnx.checker.check_model(onnx.load(str(path)))
    onnxruntime = _optional("onnxruntime")
    if onnxruntime is not None:
        session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        got = torch.from_numpy(session.run([OUTPUT], {INPUT: probe.numpy()})[0])
        _check(POLICY_ONNX, got, expected, tol)
    return None


def _optional(name: str):
    """The module, or None when it is not installed (or cannot be imported)."""
    try:
        return importlib.import_module(name)
    except ImportError:
        return None


class _quiet_onnx_logs:
    """The dynamo exporter logs every skipped torchvision op and its passes at WARNING/INFO."""

    def __enter__(self):
        self._levels = []
        for name in ("torch.onnx", "torch.export", "torch._dynamo", "onnxscript", "torch.fx"):
            lg = logging.getLogger(name)
            self._levels.append((lg, lg.level))
            lg.setLevel(logging.ERROR)
        return self

    def __exit__(self, *exc):
        for lg, level in self._levels:
            lg.setLevel(level)


def _check(name: str, got: torch.Tensor, expected: torch.Tensor, tol: float) -> None:
    err = float((got.detach().float() - expected.float()).abs().max())
    if not err <= tol:
        raise AhcError(f"{name}: its actions differ from the policy's by {err:.3g} (> {tol:g}); not exported")


def observation_scales(cfg: DictConfig) -> list[float]:
    """The per-element scale of o_t, read off the task's own ObservationBuilder (all-ones inputs,
    no noise), so the export cannot drift from what training fed the policy."""
    obs_cfg = copy.deepcopy(cfg.env.observation)
    OmegaConf.set_struct(obs_cfg, False)
    obs_cfg.noise.level = 0.0
    builder = ObservationBuilder(obs_cfg, 1, 1, torch.device("cpu"), torch.Generator())
    width = dict(LAYOUT)
    ones = {
        "gravity": width["projected_gravity"],
        "cmd": width["command"],
        "behaviour": width["behaviour"],
        "dof_pos_rel": width["dof_pos"],
        "dof_vel": width["dof_vel"],
        "last_action": width["last_action"],
        "clock": width["clock"],
    }
    scales = builder.build(**{k: torch.ones(1, w) for k, w in ones.items()})[0].tolist()
    # The builder's float32 scales, back to the decimals of the config (0.3, not 0.30000001).
    return [float(f"{s:.7g}") for s in scales]


# What each o_t component is, in the units the scales apply to.
COMPONENTS = {
    "projected_gravity": "unit gravity vector (0, 0, −1) expressed in the base frame",
    "command": "v_x (m/s), v_y (m/s), ω_z (rad/s) commanded",
    "behaviour": "behaviour command b: body_height (m, offset from base_height_target), step_frequency "
    "(Hz), pitch (rad), roll (rad), swing_height (m), stance_length (m), stance_width (m)",
    "dof_pos": "joint positions minus default_joint_pos (rad), in joint_names order",
    "dof_vel": "joint velocities (rad/s), in joint_names order",
    "last_action": "the previous policy output after clipping to ±action.clip (unscaled)",
    "clock": "sin(2π φ_foot) for FL, FR, RL, RR (see gait)",
}


def deploy_info(cfg: DictConfig, obs_dim: int, iteration: int, checkpoint: str, run_root) -> dict:
    """Everything a deploy script for the Go2 needs besides the policy file."""
    env = cfg.env
    robot = build_robot(cfg.robot, cfg.sim)
    H = int(env.history)
    scales = observation_scales(cfg)
    layout, start = [], 0
    for name, width in LAYOUT:
        layout.append(
            {
                "name": name,
                "offset": start,
                "width": width,
                "scale": scales[start : start + width],
                "meaning": COMPONENTS[name],
            }
        )
        start += width
    act = env.action
    per_joint_scale = [
        float(act.scale) * (float(act.hip_scale_factor) if j % 3 == 0 else 1.0) for j in range(12)
    ]
    dt, dec = float(cfg.sim.dt), int(cfg.sim.decimation)
    c = OmegaConf.to_container
    nominal = [float(v) for v in env.behaviour.nominal]
    return {
        "format": 1,
        "run": str(pathlib.Path(run_root).resolve()),
        "checkpoint": checkpoint,
        "checkpoint_iteration": iteration,
        "robot": {"name": robot.name, "mass_kg": robot.robot_mass},
        "policy": {
            "input": {"name": INPUT, "shape": ["batch", obs_dim], "dtype": "float32"},
            "output": {"name": OUTPUT, "shape": ["batch", 12], "dtype": "float32"},
            "normalisation": "inside the exported module: feed raw scaled observations",
            "deterministic": "the Gaussian policy's mean",
        },
        "observation": {
            "dim_per_step": OBS_DIM,
            "history_length": H,
            "history_order": "oldest_first",
            "flatten": "row-major (H, dim_per_step): o_{t-H+1}, …, o_t",
            "on_reset": "the history is filled with H copies of the first o_t",
            "o_t": "concat(component * scale) in layout order",
            "layout": layout,
            "scale": scales,
        },
        "joint_names": list(robot.joint_names),
        "default_joint_pos": [float(v) for v in robot.default_joint_pos],
        "action": {
            "scale": float(act.scale),
            "hip_scale_factor": float(act.hip_scale_factor),
            "per_joint_scale": per_joint_scale,
            "clip": float(act.clip),
            "target": "q_target = default_joint_pos + per_joint_scale * clip(action, -clip, clip)",
        },
        "pd": {
            "kp": float(robot.kp),
            "kd": float(robot.kd),
            "law": "tau = kp (q_target - q) - kd dq, clipped to ±torque_limits",
            "rate_hz": 1.0 / dt,
        },
        # What turned targets into torques in training (the actuator group): `pd` above is the law of
        # actuator=ideal_pd; network and dc_motor trained with their own (and a lag, offsets).
        "actuator": OmegaConf.to_container(actuator_cfg(cfg), resolve=True),
        "torque_limits": [float(v) for v in robot.torque_limits],
        "joint_range": [[float(a), float(b)] for a, b in robot.joint_range],
        "control": {"sim_dt_s": dt, "decimation": dec, "policy_dt_s": dt * dec, "rate_hz": 1.0 / (dt * dec)},
        "gait": {
            "foot_order": ["FL", "FR", "RL", "RR"],
            "offsets": [float(env.gait.trot_offset), 0.0, 0.0, float(env.gait.trot_offset)],
            "phase": "φ ← (φ + policy_dt · step_frequency) mod 1 after each action, before the next "
            "observation; φ = 0 at reset; φ_foot = (φ + offset) mod 1",
            "stance_fraction": float(env.gait.duration),
        },
        "behaviour": {
            "keys": list(BEHAVIOUR_KEYS),
            "nominal": dict(zip(BEHAVIOUR_KEYS, nominal, strict=True)),
            "ranges": {k: [float(v) for v in env.behaviour[k]] for k in BEHAVIOUR_KEYS},
            "base_height_target": float(env.base_height_target),
        },
        "commands": {
            "scales": {
                "lin_vel": float(env.observation.scales.lin_vel),
                "ang_vel": float(env.observation.scales.ang_vel),
            },
            "vx_limits": c(cfg.commands.vx_limits),
            "wz_limits": c(cfg.commands.wz_limits),
            "vy_range": c(cfg.commands.vy_range),
        },
        "privileged_estimate": {
            "keys": list(PRIVILEGED_KEYS),
            "note": "ẑ_p is computed inside the policy from the history; nothing to feed",
        },
    }
