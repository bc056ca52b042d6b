"""The four evaluation protocols of `ahc eval`, after the paper's §IV-B (Figs 5–6, Table II).

Each runs all its conditions × trials as one batch of envs (env i is condition i // K, trial
i % K for K trials) and returns one row per trial with exactly the columns of its CSV, which
``ahc report`` reads. Settings come from ``conf/eval/default.yaml`` (``eval.<protocol>``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from omegaconf import DictConfig

from ahc.eval import metrics
from ahc.eval.evaluator import Evaluator, Recording


@dataclass(frozen=True)
class Protocol:
    name: str
    filename: str
    columns: tuple[str, ...]
    definition: str  # written into eval.json next to the settings

    def run(self, ev: Evaluator, pcfg: DictConfig) -> list[dict]:
        return RUNNERS[self.name](ev, pcfg)


def _grid(ev: Evaluator, pcfg: DictConfig, vx: list[float], payloads: list[float]):
    """Conditions (v_x^cmd outer, payload inner) repeated K times: per-env tensors and labels."""
    k = ev.trials(pcfg)
    conds = [(float(v), float(p)) for v in vx for p in payloads]
    vx_t = torch.tensor([c[0] for c in conds]).repeat_interleave(k)
    p_t = torch.tensor([c[1] for c in conds]).repeat_interleave(k)
    labels = [(v, p, trial) for v, p in conds for trial in range(k)]
    return vx_t, p_t, labels


def _windows(rec: Recording, start: int) -> torch.Tensor:
    """(T, N) samples from step ``start`` on and before each env's fall."""
    t = torch.arange(rec.steps, device=rec.vx.device)[:, None]
    return (t >= start) & metrics.before(rec.fell_at, rec.steps)


def _f(x: torch.Tensor) -> list[float]:
    return [float(v) for v in x.detach().cpu().tolist()]


def run_max_speed(ev: Evaluator, pcfg: DictConfig) -> list[dict]:
    """Fig 5 top: ramp v_x^cmd (never more than ``lead_mps`` ahead of the robot), record the best
    ``window_s`` mean of measured v_x before a fall."""
    start, stop, rate = float(pcfg.vx_start), float(pcfg.vx_stop), float(pcfg.ramp_rate)
    T = ev.steps((stop - start) / rate + float(pcfg.hold_s))
    _, payload, labels = _grid(ev, pcfg, [start], list(pcfg.payloads_kg))
    # v_x^cmd during step t: the ramp reached at the end of that step, held at vx_stop.
    ramp = (start + rate * ev.dt * torch.arange(1, T + 1, dtype=torch.float32)).clamp(max=stop)
    rec = ev.rollout(
        payload,
        ramp[:, None].expand(T, len(labels)),
        label="eval max_speed",
        lead=float(pcfg.lead_mps),
        lead_window_s=float(pcfg.window_s),
    )
    alive = metrics.before(rec.fell_at, T)
    best = metrics.max_windowed_mean(rec.vx, alive, max(1, ev.steps(pcfg.window_s)))
    fell = rec.fell.tolist()
    return [
        {"payload_kg": p, "trial": k, "max_speed": s, "fell": int(f)}
        for (_, p, k), s, f in zip(labels, _f(best), fell, strict=True)
    ]


def _settle_and_measure(ev: Evaluator, pcfg: DictConfig, name: str):
    """Constant v_x^cmd per condition for ``settle_s`` + ``measure_s``: the recording, the
    (T, N) samples measured (after settling, before a fall) and the condition labels."""
    settle = ev.steps(pcfg.settle_s)
    T = settle + max(1, ev.steps(pcfg.measure_s))
    vx, payload, labels = _grid(ev, pcfg, list(pcfg.vx_cmd), list(pcfg.payloads_kg))
    rec = ev.rollout(payload, vx[None].expand(T, -1), label=f"eval {name}")
    return rec, _windows(rec, settle), labels


def run_tracking(ev: Evaluator, pcfg: DictConfig) -> list[dict]:
    """Fig 5 bottom: Eq 15 over ``measure_s`` after ``settle_s`` at a constant v_x^cmd."""
    rec, valid, labels = _settle_and_measure(ev, pcfg, "tracking")
    err = metrics.rmse(rec.cmd_vx, rec.vx, valid)
    fell = rec.fell.tolist()
    return [
        {"vx_cmd": v, "payload_kg": p, "trial": k, "rmse": e, "fell": int(f)}
        for (v, p, k), e, f in zip(labels, _f(err), fell, strict=True)
    ]


def run_energy(ev: Evaluator, pcfg: DictConfig) -> list[dict]:
    """Fig 6: Eq 13 mean power and Eq 14 CoT (m = robot + payload, d = forward distance ∫ v_x dt)."""
    rec, valid, labels = _settle_and_measure(ev, pcfg, "energy")
    power = metrics.mean_power(rec.power, valid)
    e = metrics.energy(rec.power, valid, rec.dt)
    d = metrics.distance(rec.vx, valid, rec.dt)
    cot = metrics.cost_of_transport(e, rec.mass, d, rec.gravity)
    # No valid sample (a fall before the window): no energy figure either.
    cot = torch.where(valid.any(0), cot, torch.full_like(cot, float("nan")))
    speed = metrics.masked_mean(rec.vx, valid)
    fell = rec.fell.tolist()
    return [
        {"vx_cmd": v, "payload_kg": p, "trial": k, "power_w": pw, "cot": c, "mean_speed": s, "fell": int(f)}
        for (v, p, k), pw, c, s, f in zip(labels, _f(power), _f(cot), _f(speed), fell, strict=True)
    ]


def course_failures(rec: Recording, settle: int, vx_cmd: float, min_progress: float, max_lateral: float):
    """Table II failures over the course after ``settle`` steps: a fall, a forward distance
    ∫ v_x dt short of ``min_progress`` of the commanded one, or a sideways drift |∫ v_y dt|
    beyond ``max_lateral`` (WTW's failure in §V). Both in the robot's frame: a heading drift
    under ω_z^cmd = 0 is a yaw-tracking error, not a failure to carry the load. Returns
    (failed, progress, lateral) per env."""
    valid = _windows(rec, settle)
    progress = metrics.distance(rec.vx, valid, rec.dt)
    lateral = metrics.distance(rec.vy, valid, rec.dt).abs()
    required = min_progress * vx_cmd * (rec.steps - settle) * rec.dt
    failed = rec.fell | (progress < required) | (lateral > max_lateral)
    return failed, progress, lateral


def run_max_payload(ev: Evaluator, pcfg: DictConfig) -> list[dict]:
    """Table II: mean v_x under a constant ``vx_cmd`` course, or a failure (see course_failures)."""
    settle = ev.steps(pcfg.settle_s)
    T = max(settle + 1, ev.steps(pcfg.course_s))
    v = float(pcfg.vx_cmd)
    vx, payload, labels = _grid(ev, pcfg, [v], list(pcfg.payloads_kg))
    rec = ev.rollout(payload, vx[None].expand(T, -1), label="eval max_payload")
    speed = metrics.masked_mean(rec.vx, _windows(rec, settle))
    failed, _, _ = course_failures(rec, settle, v, float(pcfg.min_progress), float(pcfg.max_lateral_m))
    return [
        {"payload_kg": p, "trial": k, "mean_speed": s, "failed": int(f)}
        for (_, p, k), s, f in zip(labels, _f(speed), failed.tolist(), strict=True)
    ]


RUNNERS = {
    "max_speed": run_max_speed,
    "tracking": run_tracking,
    "energy": run_energy,
    "max_payload": run_max_payload,
}

PROTOCOLS = {
    "max_speed": Protocol(
        "max_speed",
        "max_speed.csv",
        ("payload_kg", "trial", "max_speed", "fell"),
        "v_x^cmd ramps vx_start→vx_stop at ramp_rate then holds hold_s, never more than lead_mps above "
        "the measured v_x (its exponential mean over window_s); max_speed = max over time of the "
        "window_s mean of measured base-frame v_x, windows ending before a fall (0 if none); a trial "
        "carried its payload when it did not fall and max_speed >= report.moving_speed",
    ),
    "tracking": Protocol(
        "tracking",
        "tracking.csv",
        ("vx_cmd", "payload_kg", "trial", "rmse", "fell"),
        "constant v_x^cmd from a standing start; Eq 15 RMSE of v_x over measure_s after settle_s, "
        "samples before a fall only (nan if none)",
    ),
    "energy": Protocol(
        "energy",
        "energy.csv",
        ("vx_cmd", "payload_kg", "trial", "power_w", "cot", "mean_speed", "fell"),
        "constant v_x^cmd; over measure_s after settle_s: power_w = mean Eq 13 P, cot = Eq 14 "
        "∫P dt / (m g d) with m = robot + payload and d = ∫ v_x dt, the base-frame forward distance, mean_speed = mean v_x",
    ),
    "max_payload": Protocol(
        "max_payload",
        "max_payload.csv",
        ("payload_kg", "trial", "mean_speed", "failed"),
        "v_x^cmd = vx_cmd for course_s; mean_speed = mean v_x after settle_s; failed = a fall, or "
        "forward distance ∫ v_x dt after settle_s < min_progress × vx_cmd × (course_s − settle_s), "
        "or sideways drift |∫ v_y dt| after settle_s > max_lateral_m (base frame)",
    ),
}
