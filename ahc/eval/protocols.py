"""The four evaluation protocols of `ahc eval`, after the paper's §IV-B (Figs 5–6, Table II).

Each runs all its conditions × trials as one batch of envs (env i is condition i // K, trial
i % K for K trials) and returns one row per trial with exactly the columns of its CSV, which
``ahc report`` reads. Settings come from the ``eval`` group (``eval.<protocol>``, :mod:`ahc.eval.config`).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from omegaconf import DictConfig

from ahc.eval import failures, metrics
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
    assert rec.torque_frac is not None  # Recording.__post_init__ fills it
    alive = metrics.before(rec.fell_at, T)
    best = metrics.max_windowed_mean(rec.vx, alive, max(1, ev.steps(pcfg.window_s)))
    rows = [
        {
            "payload_kg": p,
            "trial": k,
            "max_speed": s,
            "fell": int(f),
            "torque_limited": int(q),
            "torque_frac": tf,
        }
        for (_, p, k), s, f, q, tf in zip(
            labels, _f(best), rec.fell.tolist(), rec.torque_limited.tolist(), _f(rec.torque_frac), strict=True
        )
    ]
    # The mode under the run's report.moving_speed; `ahc report` derives it again from the
    # columns above with its own.
    mode = failures.modes("max_speed", failures.columns(rows), ev.moving_speed)
    return [{**r, "failure": m} for r, m in zip(rows, mode, strict=True)]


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
    """Table II failures over the course after ``settle`` steps: a joint held at its torque
    limit (:class:`~ahc.eval.evaluator.TorqueWatch`), a fall, a forward distance ∫ v_x dt short
    of ``min_progress`` of the commanded one, or a sideways drift |∫ v_y dt| beyond
    ``max_lateral`` (WTW's failure in §V). Both in the robot's frame: a heading drift under
    ω_z^cmd = 0 is a yaw-tracking error, not a failure to carry the load. Returns (mode,
    progress, lateral) per env, the mode as :mod:`ahc.eval.failures` names it."""
    valid = _windows(rec, settle)
    progress = metrics.distance(rec.vx, valid, rec.dt)
    lateral = metrics.distance(rec.vy, valid, rec.dt).abs()
    required = min_progress * vx_cmd * (rec.steps - settle) * rec.dt
    masks = [rec.torque_limited, rec.fell, progress < required, lateral > max_lateral]
    names = failures.MODES["max_payload"][:4]
    mode = failures.first_mode(
        [(m.cpu().numpy(), n) for m, n in zip(masks, names, strict=True)], rec.fell.numel()
    )
    return mode, progress, lateral


def run_max_payload(ev: Evaluator, pcfg: DictConfig) -> list[dict]:
    """Table II: mean v_x under a constant ``vx_cmd`` course, or a failure (see course_failures)."""
    settle = ev.steps(pcfg.settle_s)
    T = max(settle + 1, ev.steps(pcfg.course_s))
    v = float(pcfg.vx_cmd)
    vx, payload, labels = _grid(ev, pcfg, [v], list(pcfg.payloads_kg))
    rec = ev.rollout(payload, vx[None].expand(T, -1), label="eval max_payload")
    speed = metrics.masked_mean(rec.vx, _windows(rec, settle))
    mode, progress, lateral = course_failures(
        rec, settle, v, float(pcfg.min_progress), float(pcfg.max_lateral_m)
    )
    assert rec.torque_frac is not None  # Recording.__post_init__ fills it
    limited, frac = rec.torque_limited.tolist(), _f(rec.torque_frac)
    per_env = zip(labels, _f(speed), mode, _f(progress), _f(lateral), limited, frac, strict=True)
    return [
        {
            "payload_kg": p,
            "trial": k,
            "mean_speed": s,
            "failed": int(m != failures.NONE),
            "progress_m": d,
            "lateral_m": y,
            "torque_limited": int(q),
            "torque_frac": tf,
            "failure": m,
        }
        for (_, p, k), s, m, d, y, q, tf in per_env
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
        ("payload_kg", "trial", "max_speed", "fell", "torque_limited", "torque_frac", "failure"),
        "v_x^cmd ramps vx_start→vx_stop at ramp_rate then holds hold_s, never more than lead_mps above "
        "the measured v_x (its exponential mean over window_s); max_speed = max over time of the "
        "window_s mean of measured base-frame v_x, windows ending before a fall (0 if none); "
        "torque_limited = before any fall one joint sat at its torque limit for more than "
        "eval.torque_limit.max_fraction of some eval.torque_limit.window_s, torque_frac = the largest "
        "such fraction; "
        "a trial carried its payload when it was not torque_limited, did not fall and max_speed >= "
        "report.moving_speed; failure = the first of torque_limit, fall, slow that applies, else none",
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
        (
            "payload_kg",
            "trial",
            "mean_speed",
            "failed",
            "progress_m",
            "lateral_m",
            "torque_limited",
            "torque_frac",
            "failure",
        ),  # fmt: skip
        "v_x^cmd = vx_cmd for course_s; mean_speed = mean v_x after settle_s; progress_m = forward "
        "distance ∫ v_x dt and lateral_m = sideways drift |∫ v_y dt| after settle_s (base frame), before "
        "a fall; torque_limited, torque_frac as in max_speed; failure = the first that applies of "
        "torque_limit, fall, no_progress (progress_m < min_progress × vx_cmd × (course_s − settle_s)), "
        "lateral_drift (lateral_m > max_lateral_m), else none; failed = failure is not none",
    ),
}
