"""Calibrating the energy gate (Eq 12) from a trained policy's finished segments.

``python -m ahc.eval.gate_calibration RUN [--quantile 0.5] [--plot FILE]`` reads
``RUN/segments.pt`` (the gate's segment log, written with every checkpoint) and, over the
*tracked* segments (no fall, r̄_vx >= γ_v and r̄_ωz >= γ_ω: the matchups the energy term decides),

1. fits the policy's power as P / ((m + m_p) g) ≈ a + b |v_x| + c |ω_z| (least squares);
2. proposes Eq 12's scale factors so that its denominator follows that power: λ_x = 1 (the unit),
   ε = a / b, λ_z = c / b, which makes the exponent of a typical tracked segment b at every
   speed, so one γ_en judges slow and fast matchups alike;
3. proposes γ_en as the lowest, over |v_x| bands of at least MIN_BAND tracked segments, of the
   band's ``quantile`` of r̄_en under those factors: no speed band loses more than that share of
   its tracked matchups (a trained policy's power is not affine in |v_x|, so one quantile over
   all segments would reject whole bands: docs/gate.md).

It prints r̄_en's quantiles per |v_x| band under the current and the proposed factors, and the
share of tracked segments each would reject. Runs on the CPU in a second.
"""

from __future__ import annotations

import argparse
import math
import pathlib

import torch

BANDS = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.5)  # m/s of measured |v_x|
MIN_BAND = 50  # tracked segments for a band's quantile to count


def load(run: pathlib.Path) -> tuple[dict[str, torch.Tensor], dict]:
    from omegaconf import OmegaConf

    seg = torch.load(run / "segments.pt", weights_only=True)
    cfg = OmegaConf.load(run / ".hydra" / "config.yaml")
    return seg, cfg


def tracked(seg: dict[str, torch.Tensor], gamma_v: float, gamma_w: float) -> torch.Tensor:
    return (seg["fell"] == 0) & (seg["r_vx"] >= gamma_v) & (seg["r_wz"] >= gamma_w) & (seg["steps"] > 0)


def r_en(seg, mask, lambda_x: float, lambda_z: float, epsilon: float, gravity: float) -> torch.Tensor:
    """Eq 12 on segment means (the mean of per-step r_en is not this; it is the calibration's
    working figure, and the log keeps the per-step mean as ``r_en`` beside it)."""
    denom = seg["total_mass"][mask] * (
        lambda_x * seg["abs_vx"][mask] + lambda_z * seg["abs_wz"][mask] + epsilon
    )
    return torch.exp(-seg["power"][mask] / (denom * gravity))


def fit_power(seg, mask, gravity: float) -> tuple[float, float, float]:
    """(a, b, c) of P / (m g) ≈ a + b |v_x| + c |ω_z| over the masked segments."""
    y = (seg["power"][mask] / (seg["total_mass"][mask] * gravity)).double()
    x = torch.stack([torch.ones_like(y), seg["abs_vx"][mask].double(), seg["abs_wz"][mask].double()], 1)
    coef = torch.linalg.lstsq(x, y[:, None]).solution.squeeze(1)
    return tuple(float(v) for v in coef)


def calibrate(seg, gate, success, quantile: float) -> dict:
    g = float(gate.gravity)
    m = tracked(seg, float(success.gamma_v), float(success.gamma_w))
    n = int(m.sum())
    if n < 10:
        raise ValueError(f"{n} tracked segments in the log: too few to calibrate from")
    a, b, c = fit_power(seg, m, g)
    if not b > 0:
        raise ValueError(
            f"power does not grow with speed in this log (b = {b:.3g}): calibrate from a trained policy"
        )
    current = dict(lambda_x=float(gate.lambda_x), lambda_z=float(gate.lambda_z), epsilon=float(gate.epsilon))
    proposed = dict(lambda_x=1.0, lambda_z=max(c / b, 0.0), epsilon=max(a / b, 1e-3))
    r_cur = r_en(seg, m, gravity=g, **current)
    r_new = r_en(seg, m, gravity=g, **proposed)
    per_band = [
        torch.quantile(r_new[sel].double(), quantile)
        for _, _, sel in _band_masks(seg["abs_vx"][m])
        if int(sel.sum()) >= MIN_BAND
    ]
    gamma = float(min(per_band)) if per_band else float(torch.quantile(r_new.double(), quantile))
    return {
        "tracked": n,
        "segments": int(seg["power"].numel()),
        "fit": {"a": a, "b": b, "c": c},
        "current": {**current, "gamma_en": float(gate.gamma_en)},
        "proposed": {**proposed, "gamma_en": gamma},
        "rejected_current": float((r_cur < float(gate.gamma_en)).double().mean()),
        "rejected_proposed": float((r_new < gamma).double().mean()),
        "bands": _bands(seg, m, r_cur, r_new, float(gate.gamma_en), gamma),
    }


def _quantiles(r: torch.Tensor) -> list[float]:
    return [float(v) for v in torch.quantile(r.double(), torch.tensor([0.1, 0.5, 0.9]).double())]


def _band_masks(vx: torch.Tensor):
    """(lo, hi, mask of ``vx`` in [lo, hi)) for each |v_x| band."""
    for lo, hi in zip(BANDS[:-1], BANDS[1:], strict=True):
        yield lo, hi, (vx >= lo) & (vx < hi)


def _bands(seg, mask, r_cur, r_new, gamma_cur, gamma_new) -> list[dict]:
    rows = []
    for lo, hi, sel in _band_masks(seg["abs_vx"][mask]):
        k = int(sel.sum())
        if k == 0:
            continue
        rows.append(
            {
                "band": f"{lo:g}-{hi:g}",
                "n": k,
                "power_w_median": float(seg["power"][mask][sel].median()),
                "r_en_current_q10_q50_q90": _quantiles(r_cur[sel]),
                "rejected_current": float((r_cur[sel] < gamma_cur).double().mean()),
                "r_en_proposed_q10_q50_q90": _quantiles(r_new[sel]),
                "rejected_proposed": float((r_new[sel] < gamma_new).double().mean()),
            }
        )
    return rows


def _fmt(q: list[float]) -> str:
    return " / ".join(f"{v:.2f}" for v in q)


def main(argv: list[str] | None = None) -> int:
    from rich.console import Console
    from rich.table import Table

    from ahc.errors import AhcError

    p = argparse.ArgumentParser(
        prog="python -m ahc.eval.gate_calibration", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("run", type=pathlib.Path, help="a run folder with segments.pt")
    p.add_argument(
        "--quantile",
        type=float,
        default=0.1,
        help="the most of any speed band's tracked segments the gate rejects",
    )
    args = p.parse_args(argv)
    console = Console()
    try:
        if not (args.run / "segments.pt").is_file():
            raise AhcError(f"{args.run}: no segments.pt (train with gate.log_segments > 0, then checkpoint)")
        if not 0.0 < args.quantile < 1.0:
            raise AhcError(f"--quantile={args.quantile:g}: must be in (0, 1)")
        seg, cfg = load(args.run)
        out = calibrate(seg, cfg.gate, cfg.success, args.quantile)
    except (AhcError, ValueError, OSError) as e:
        console.print(f"error: {e}", markup=False, highlight=False)
        return 2
    f = out["fit"]
    console.print(
        f"{out['tracked']} tracked of {out['segments']} logged segments; "
        f"P/(m g) ≈ {f['a']:.3f} + {f['b']:.3f}|v_x| + {f['c']:.3f}|ω_z|"
    )
    cur, new = out["current"], out["proposed"]
    for label, d, rej in (
        ("current", cur, out["rejected_current"]),
        ("proposed", new, out["rejected_proposed"]),
    ):
        console.print(
            f"{label:9s} λ_x={d['lambda_x']:.3g} λ_z={d['lambda_z']:.3g} ε={d['epsilon']:.3g} "
            f"γ_en={d['gamma_en']:.3g}: rejects {rej:.0%} of tracked segments"
        )
    t = Table(title="r̄_en of tracked segments by measured |v_x| (q10 / q50 / q90)")
    for col in ("|v_x| (m/s)", "n", "median P (W)", "current", "rejected", "proposed", "rejected "):
        t.add_column(col, justify="right")
    for r in out["bands"]:
        t.add_row(
            r["band"], str(r["n"]), f"{r['power_w_median']:.0f}", _fmt(r["r_en_current_q10_q50_q90"]),
            f"{r['rejected_current']:.0%}", _fmt(r["r_en_proposed_q10_q50_q90"]), f"{r['rejected_proposed']:.0%}",
        )  # fmt: skip
    console.print(t)
    if math.isfinite(new["gamma_en"]):
        console.print(
            f"to use: gate.lambda_x={new['lambda_x']:.3g} gate.lambda_z={new['lambda_z']:.3g} "
            f"gate.epsilon={new['epsilon']:.3g} gate.gamma_en={new['gamma_en']:.3g}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
