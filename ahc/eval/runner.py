"""``ahc eval RUN``: load a run's policy, step batched envs under fixed commands, write RUN/eval/.

A protocol (:mod:`ahc.eval.protocols`) asks :meth:`Evaluator.rollout` for one batch of envs,
N = conditions × trials, each with its payload and its v_x^cmd schedule; the rollout steps them
all in parallel with the deterministic policy (the action mean) and returns the recorded time
series, from which the protocol computes its metrics (:mod:`ahc.eval.metrics`).
"""

from __future__ import annotations

import copy
import csv
import json
import logging
import math
import os
import pathlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
from omegaconf import DictConfig, OmegaConf

from ahc import preflight
from ahc.errors import ConfigError, RunDirError, brief
from ahc.eval.config import protocol_names, resolve_trials, run_config
from ahc.eval.files import atomic_write, atomic_write_text
from ahc.rundir import RunDir, load_checkpoint

log = logging.getLogger("ahc.eval")

Policy = Callable[[torch.Tensor], torch.Tensor]
EVAL_JSON = "eval.json"
# Progress display per rollout: bar refreshes (each counts falls: one host sync on a GPU) and,
# off a terminal, log lines.
PROGRESS_UPDATES, PROGRESS_LOG_LINES = 100, 10


@dataclass
class Recording:
    """What one batched rollout recorded, per control step t (after it) and env n."""

    vx: torch.Tensor  # (T, N) measured base-frame forward velocity (m/s), before any reset
    vy: torch.Tensor  # (T, N) measured base-frame lateral velocity (m/s)
    cmd_vx: torch.Tensor  # (T, N) v_x^cmd in force during step t
    power: torch.Tensor  # (T, N) Eq 13 (W), the simulator's substep average
    fell_at: torch.Tensor  # (N,) step of the first fall or blow-up; T if none
    mass: torch.Tensor  # (N,) robot + payload (kg)
    dt: float  # control period (s)
    gravity: float  # |g| of the simulated world (m/s²)

    @property
    def steps(self) -> int:
        return self.vx.shape[0]

    @property
    def fell(self) -> torch.Tensor:
        return self.fell_at < self.steps


def eval_physics(cfg: DictConfig) -> DictConfig:
    """A copy of ``cfg`` whose ``env`` randomises only what ``eval.*`` keeps (conf/eval/default.yaml).

    Off means the nominal value the task uses without randomisation: mid-range friction and
    contact damping, gain and strength factors 1, no CoM offset, no pushes, no initial noise.
    """
    cfg = copy.deepcopy(cfg)
    OmegaConf.set_struct(cfg, False)
    ev, env = cfg.eval, cfg.env
    rnd = env.randomize
    # Episodes neither time out nor resample during a protocol (the rollout sets the lengths);
    # a random first-episode offset would only shorten them.
    env.random_initial_episode_time = False
    if not ev.domain_randomization:
        for key in ("friction", "contact_damping"):
            mid = sum(float(v) for v in rnd[key]) / 2
            rnd[key] = [mid, mid]
        for key in ("kp_factor", "kd_factor", "motor_strength"):
            rnd[key] = [1.0, 1.0]
        rnd.payload_com = [0.0 for _ in rnd.payload_com]
    if not ev.pushes:
        rnd.push_max_vel = 0.0
    if not ev.init_noise:
        rnd.init_joint_noise = 0.0
        rnd.init_base_vel = 0.0
        rnd.init_random_yaw = False
    if not ev.observation_noise:
        env.observation.noise.level = 0.0
    return cfg


def eval_device(cfg: DictConfig) -> torch.device:
    """The run's device (or ``device=``), as training resolves it; a one-line error without CUDA."""
    from ahc.placement import resolve_device

    try:
        device = resolve_device(cfg.device, cfg.sim)
    except RuntimeError as exc:
        raise ConfigError(f"device={cfg.device}: {str(exc).splitlines()[0]}") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device={cfg.device}: CUDA is not available on this machine")
    return device


def load_policy(cfg: DictConfig, ckpt: dict, device: torch.device) -> torch.nn.Module:
    """The checkpoint's actor-critic (built from the run's ``algo`` config), in eval mode."""
    from ahc.envs.observations import OBS_DIM, PRIVILEGED_KEYS
    from ahc.rl.networks import ActorCritic

    ac = ActorCritic(cfg.algo, int(cfg.env.history) * OBS_DIM, len(PRIVILEGED_KEYS), 12)
    try:
        ac.load_state_dict(ckpt["ppo"]["model"])
    except (KeyError, TypeError, RuntimeError) as exc:
        raise RunDirError(f"checkpoint does not match the run's config: {brief(exc)}") from None
    return ac.to(device).eval()


def run_policy(run: RunDir, cfg: DictConfig) -> tuple[Policy, torch.device, int]:
    """The deterministic policy of checkpoint ``eval.checkpoint`` on the run's device (``device=``),
    and the checkpoint's iteration. Sets torch's thread count (``torch_threads``) on the way."""
    ckpt = load_checkpoint(run, str(cfg.eval.checkpoint), map_location="cpu")
    device = eval_device(cfg)
    torch.set_num_threads(int(cfg.torch_threads))
    ac = load_policy(cfg, ckpt, device)
    return ac.policy_inference().eval(), device, int(ckpt["iteration"])


class Evaluator:
    """Builds batched envs at evaluation settings and rolls the policy out in them."""

    def __init__(self, cfg: DictConfig, policy: Policy, device: torch.device | str):
        self.cfg = eval_physics(cfg)
        self.policy = policy
        self.device = torch.device(device)
        self.seed = int(cfg.eval.seed)
        self.dt = float(cfg.sim.dt) * int(cfg.sim.decimation)
        self.progress_factory = None  # set by evaluate(); None: no progress display

    def trials(self, pcfg: DictConfig) -> int:
        return resolve_trials(pcfg.trials, self.cfg, self.device.type)

    def steps(self, seconds: float) -> int:
        return max(0, round(float(seconds) / self.dt))

    def build(self, payload_kg: torch.Tensor, vx_cmd: torch.Tensor, steps: int):
        """(sim, task) with one env per entry of ``payload_kg`` / ``vx_cmd`` (N,), reset."""
        from ahc.curriculum.factory import build_curricula
        from ahc.envs.sim import make_simulator
        from ahc.envs.task import VelocityTask

        n = int(payload_kg.numel())
        sim = make_simulator(self.cfg, n, self.device)
        velocity, payload, gate = build_curricula(self.cfg, num_envs=n, device=self.device)
        task = VelocityTask(self.cfg, sim, velocity, payload, gate, seed=self.seed)
        # No time-out and no command resampling inside a protocol.
        task.max_episode_steps = task.resample_steps = steps + 1
        zeros = torch.zeros(n, device=self.device)
        task.fixed_command = torch.stack([vx_cmd.to(self.device, torch.float32), zeros, zeros], 1)
        task.fixed_payload = payload_kg.to(self.device, torch.float32)
        task.fixed_behaviour = task.behaviour_nominal
        return sim, task

    @torch.no_grad()
    def rollout(
        self,
        payload_kg: torch.Tensor,
        cmd_vx: torch.Tensor,
        *,
        label: str,
        lead: float | None = None,
        lead_window_s: float = 1.0,
    ) -> Recording:
        """Step N envs for T steps; ``cmd_vx`` (T, N) is v_x^cmd during each step (v_y = ω_z = 0).

        ``lead`` (m/s): the command is held to at most the measured v_x (an exponential mean
        over ``lead_window_s``) plus ``lead``, as an operator stops pushing the stick when the
        robot stops speeding up; the recording holds the commands given.
        """
        from ahc.envs.observations import PRIVILEGED_KEYS

        T, n = cmd_vx.shape
        dev = self.device
        cmd_vx = cmd_vx.to(dev, torch.float32)
        sim, task = self.build(payload_kg, cmd_vx[0], T)
        try:
            ivx, ivy = PRIVILEGED_KEYS.index("v_x"), PRIVILEGED_KEYS.index("v_y")
            obs, _ = task.reset()
            rec = Recording(
                vx=torch.zeros(T, n, device=dev),
                vy=torch.zeros(T, n, device=dev),
                cmd_vx=cmd_vx,
                power=torch.zeros(T, n, device=dev),
                fell_at=torch.full((n,), T, dtype=torch.long, device=dev),
                mass=sim.total_mass.clone(),
                dt=self.dt,
                gravity=float(torch.linalg.vector_norm(torch.as_tensor(sim.robot.model.opt.gravity))),
            )
            zeros = torch.zeros(n, device=dev)
            refresh = max(1, T // PROGRESS_UPDATES)
            if lead is not None:
                rec.cmd_vx = cmd_vx.clone()
                followed = torch.zeros(n, device=dev)
                alpha = min(1.0, self.dt / max(lead_window_s, self.dt))
            with self._progress(T, label) as bar:
                for t in range(T):
                    if lead is not None:
                        rec.cmd_vx[t] = torch.minimum(cmd_vx[t], followed + lead)
                    task.cmd = torch.stack([rec.cmd_vx[t], zeros, zeros], 1)
                    r = task.step(self.policy(obs))
                    # final_priv holds the state this step reached, before a fallen env's reset.
                    rec.vx[t] = r.final_priv[:, ivx]
                    rec.vy[t] = r.final_priv[:, ivy]
                    if lead is not None:
                        followed += alpha * (rec.vx[t] - followed)
                    rec.power[t] = sim.power
                    first = r.terminated & (rec.fell_at == T)
                    rec.fell_at = torch.where(first, t, rec.fell_at)
                    obs = r.obs
                    if bar is not None and ((t + 1) % refresh == 0 or t + 1 == T):
                        bar.update(t + 1, {"envs": n, "fell": int((rec.fell_at < T).sum())})
        finally:
            # The CPU backend's thread pool; a protocol builds a fresh simulator per batch.
            close = getattr(sim, "close", None)
            if close is not None:
                close()
        return rec

    def _progress(self, total: int, label: str):
        import contextlib

        if self.progress_factory is None:
            return contextlib.nullcontext(None)
        return self.progress_factory(total, label)


# ---------------------------------------------------------------- the command


def _progress_factory(total: int, label: str):
    from ahc.progress import Progress

    return Progress(total, label, log_every=max(1, total // PROGRESS_LOG_LINES))


def evaluate(run_dir: str | os.PathLike, overrides: Sequence[str] = (), *, console=None) -> dict:
    """Run the configured protocols (and video) on ``run_dir``; returns what eval.json holds."""
    from ahc.eval import protocols, summary

    t_start = time.perf_counter()
    run = RunDir(run_dir)
    cfg = run_config(run, overrides)
    names = protocol_names(cfg)
    # Before minutes of rollouts: the results can be written, and the run's setup runs here.
    preflight.writable(run.eval, str(run.eval))
    preflight.environment(cfg, logger=False)  # evaluation logs nothing to the run's logger
    if cfg.eval.video.enabled:
        from ahc.eval.video import configure_gl, require_encoder

        # Before any simulator is built: mujoco reads MUJOCO_GL when it is first imported, and
        # a missing encoder should fail now, not after the protocols.
        require_encoder()
        configure_gl(cfg.eval.video)
    ckpt_name = str(cfg.eval.checkpoint)
    policy, device, iteration = run_policy(run, cfg)

    if console is None:
        from rich.console import Console

        console = Console()
    from rich.markup import escape

    console.print(
        f"[bold]ahc eval[/bold] {escape(str(run.root))}  checkpoint {escape(ckpt_name)} (iteration {iteration})  "
        f"device {device}  sim {cfg.sim.name}",
        soft_wrap=True,
    )
    ev = Evaluator(cfg, policy, device)
    ev.progress_factory = _progress_factory
    run.eval.mkdir(parents=True, exist_ok=True)
    info = _load_eval_json(run.eval / EVAL_JSON)
    base = {
        "run": str(run.root.resolve()),
        "checkpoint": ckpt_name,
        "checkpoint_iteration": iteration,
        "device": str(device),
        "sim": str(cfg.sim.name),
    }
    for name in names:
        proto = protocols.PROTOCOLS[name]
        pcfg = cfg.eval[name]
        t0 = time.perf_counter()
        rows = proto.run(ev, pcfg)
        wall = time.perf_counter() - t0
        path = run.eval / proto.filename
        write_csv(path, proto.columns, rows)
        settings = OmegaConf.to_container(pcfg, resolve=True)
        settings["trials"] = ev.trials(pcfg)
        info["protocols"][name] = {
            **base,
            "file": proto.filename,
            "settings": settings,
            "definition": proto.definition,
            "num_envs": len(rows),
            "wall_time_s": round(wall, 3),
        }
        summary.print_table(console, name, rows, pcfg, wall, cfg.report)
        if name in summary.CAPACITY_NAMES:
            r = cfg.report
            cap = summary.capacity(rows, name, float(r.failure_fraction), float(r.moving_speed))
            info.setdefault("max_payload_kg", {})[name] = {
                "name": summary.CAPACITY_NAMES[name],
                "kg": cap,
                "failure_fraction": float(r.failure_fraction),
                "moving_speed": float(r.moving_speed),
            }
        # After every protocol: an eval stopped later (a time limit, a lost machine) keeps
        # what it finished, with the checkpoint it used.
        atomic_write_text(run.eval / EVAL_JSON, json.dumps(info, indent=2, default=str) + "\n")
    if cfg.eval.video.enabled:
        from ahc.eval.video import render_video

        t0 = time.perf_counter()
        out = render_video(ev, cfg.eval.video, run.eval)
        info["video"] = {
            **base,
            "files": [p.name for p in out],
            "wall_time_s": round(time.perf_counter() - t0, 3),
        }
        for p in out:
            console.print(f"video: {p}", soft_wrap=True, markup=False)
    info.update(base)
    info["eval"] = {
        k: OmegaConf.to_container(cfg.eval, resolve=True)[k]
        for k in ("protocols", "trials", "trials_cuda", "trials_cpu", "seed")
    }
    info["eval"]["trials_resolved"] = resolve_trials(cfg.eval.trials, cfg, device.type)
    info["physics"] = {
        k: bool(cfg.eval[k]) for k in ("domain_randomization", "pushes", "init_noise", "observation_noise")
    }
    info["behaviour_nominal"] = list(OmegaConf.to_container(cfg.env.behaviour.nominal))
    info["control_dt_s"] = ev.dt
    info["overrides"] = list(overrides)
    info["wall_time_s"] = round(time.perf_counter() - t_start, 3)
    info["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    atomic_write_text(run.eval / EVAL_JSON, json.dumps(info, indent=2, default=str) + "\n")
    console.print(f"wrote {run.eval}/ in {info['wall_time_s']:.1f} s", soft_wrap=True, markup=False)
    return info


def _load_eval_json(path: pathlib.Path) -> dict:
    """The previous eval.json, so that evaluating one protocol keeps the others' entries."""
    try:
        info = json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, ValueError):
        info = {}
    if not isinstance(info, dict) or not isinstance(info.get("protocols"), dict):
        info = {**(info if isinstance(info, dict) else {}), "protocols": {}}
    return info


def _fmt(v) -> str:
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    return str(v)


def write_csv(path: pathlib.Path, columns: Sequence[str], rows: Sequence[dict]) -> None:
    """Exactly ``columns``, one row per trial, written atomically."""

    def write(tmp: pathlib.Path) -> None:
        with tmp.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(columns)
            for r in rows:
                w.writerow([_fmt(r[c]) for c in columns])

    atomic_write(path, write)
