"""``ahc eval RUN``: load a run's policy, step batched envs under fixed commands, write RUN/eval/.

Each protocol (:mod:`ahc.eval.protocols`) runs its batch of envs through an
:class:`~ahc.eval.evaluator.Evaluator`; this module runs the protocols, writes one CSV per
protocol and eval.json (what was run, on what, with which settings), and prints the tables.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import os
import pathlib
import time
from collections.abc import Sequence
from typing import cast

from omegaconf import OmegaConf

from ahc import actuator_record, preflight
from ahc.eval import capacity, failures, protocols, summary
from ahc.eval.config import protocol_names, resolve_trials, run_config
from ahc.eval.evaluator import Evaluator
from ahc.eval.files import atomic_write, atomic_write_text
from ahc.eval.policy import run_policy
from ahc.eval.video import configure_gl, render_video, require_encoder
from ahc.progress import Progress
from ahc.report.settings import ReportSettings
from ahc.rundir import RunDir, own, owns_runs

log = logging.getLogger("ahc.eval")

EVAL_JSON = "eval.json"
# Progress lines per rollout off a terminal (ahc.eval.evaluator sets the bar's refreshes).
PROGRESS_LOG_LINES = 10


def _progress_factory(total: int, label: str) -> Progress:
    return Progress(total, label, log_every=max(1, total // PROGRESS_LOG_LINES))


@owns_runs
def evaluate(run_dir: str | os.PathLike, overrides: Sequence[str] = (), *, console=None) -> dict:
    """Run the configured protocols (and video) on ``run_dir``; returns what eval.json holds."""
    t_start = time.perf_counter()
    run = RunDir(run_dir)
    cfg = run_config(run, overrides)
    names = protocol_names(cfg)
    # Before minutes of rollouts: the results can be written, and the run's setup runs here.
    preflight.writable(run.eval, str(run.eval))
    preflight.environment(cfg, logger=False)  # evaluation logs nothing to the run's logger
    if cfg.eval.video.enabled:
        # Before any simulator is built: mujoco reads MUJOCO_GL when it is first imported, and
        # a missing encoder should fail now, not after the protocols.
        require_encoder()
        configure_gl(cfg.eval.video)
    ckpt_name = str(cfg.eval.checkpoint)
    # One writer of the run folder, none while it trains or is evaluated: before the checkpoint
    # is read, which a trainer may be writing.
    own(run.root, "ahc eval")
    policy, device, iteration, source = run_policy(run, cfg, with_source=True)
    preflight.check_eval_memory(cfg, names, device)

    if console is None:
        from rich.console import Console

        console = Console()
    from rich.markup import escape

    console.print(
        f"[bold]ahc eval[/bold] {escape(str(run.root))}  checkpoint {escape(ckpt_name)} "
        f"({escape(source)}, iteration {iteration})  "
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
        "policy_file": source,
        "device": str(device),
        "sim": str(cfg.sim.name),
        "actuator": str(cfg.actuator.name),
    }
    if (sha := actuator_record.digest(cfg.actuator)) is not None:  # the user's file: which one
        base["actuator_sha256"] = sha
    for name in names:
        proto = protocols.PROTOCOLS[name]
        pcfg = cfg.eval[name]
        t0 = time.perf_counter()
        rows = proto.run(ev, pcfg)
        wall = time.perf_counter() - t0
        path = run.eval / proto.filename
        write_csv(path, proto.columns, rows)
        settings = cast(dict, OmegaConf.to_container(pcfg, resolve=True))  # of a DictConfig: a dict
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
            info.setdefault("max_payload_kg", {})[name] = _capacities(name, rows, cfg)
            cap = info["max_payload_kg"][name]
            console.print(f"  50 % failure payload: {cap['fifty_text']}", soft_wrap=True, markup=False)
        # After every protocol: an eval stopped later (a time limit, a lost machine) keeps
        # what it finished, with the checkpoint it used.
        atomic_write_text(run.eval / EVAL_JSON, json.dumps(info, indent=2, default=str) + "\n")
    if cfg.eval.video.enabled:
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
    eval_settings = cast(dict, OmegaConf.to_container(cfg.eval, resolve=True))  # of a DictConfig: a dict
    info["eval"] = {k: eval_settings[k] for k in ("protocols", "trials", "trials_cuda", "trials_cpu", "seed")}
    info["eval"]["trials_resolved"] = resolve_trials(cfg.eval.trials, cfg, device.type)
    info["torque_limit"] = OmegaConf.to_container(cfg.eval.torque_limit, resolve=True)
    info["physics"] = {
        k: bool(cfg.eval[k]) for k in ("domain_randomization", "pushes", "init_noise", "observation_noise")
    }
    info["behaviour_nominal"] = list(cast(list, OmegaConf.to_container(cfg.env.behaviour.nominal)))
    info["control_dt_s"] = ev.dt
    info["overrides"] = list(overrides)
    info["wall_time_s"] = round(time.perf_counter() - t_start, 3)
    info["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    atomic_write_text(run.eval / EVAL_JSON, json.dumps(info, indent=2, default=str) + "\n")
    console.print(f"wrote {run.eval}/ in {info['wall_time_s']:.1f} s", soft_wrap=True, markup=False)
    return info


def _capacities(name: str, rows: list[dict], cfg) -> dict:
    """eval.json's entry for a capacity protocol (:func:`ahc.eval.capacity.run_capacity`): under
    ``report.moving_speed``, and for max_speed at each of ``report.carried_speeds`` too, as
    ``ahc report`` computes them."""
    settings = ReportSettings.from_config(cfg)
    data = failures.columns(rows)
    ff, moving, boot = settings.failure_fraction, settings.moving_speed, settings.boot

    def one(speed: float) -> dict:
        c = capacity.run_capacity(name, data, moving_speed=speed, failure_fraction=ff, boot=boot)
        return {**c, "fifty": c["fifty"].as_json(), "fifty_text": summary.fifty_text(c["fifty"])}

    out = {
        "name": summary.CAPACITY_NAMES[name],
        **one(moving),
        "failure_fraction": ff,
        "moving_speed": moving,
    }
    if name == "max_speed":
        out["by_carried_speed"] = {f"{s:g}": one(s) for s in settings.carried_speeds}
    return out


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
