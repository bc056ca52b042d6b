"""Calibrating the energy gate (Eq 12) from trained policies' finished segments.

``python -m ahc.eval.gate_calibration RUN [RUN ...] [--share Q] [--statistic segment]``: the fit
of the tracked segments' power, the proposed factors and γ_en per band, and what each gate
rejects are docs/gate.md's "Calibrating γ_en, λ_x, λ_z (and ε)"."""

from __future__ import annotations

import argparse
import dataclasses
import pathlib

import torch
from omegaconf import DictConfig, ListConfig

from ahc.config import compose
from ahc.curriculum.gate import (
    ABS_VX,
    GateParams,
    SegmentLog,
    band_index,
    decide,
    energy_statistic,
    tracked,
)
from ahc.errors import AhcError


def load(run: pathlib.Path) -> tuple[dict[str, torch.Tensor], DictConfig | ListConfig]:
    from omegaconf import OmegaConf

    seg = torch.load(run / "segments.pt", weights_only=True)
    cfg = OmegaConf.load(run / ".hydra" / "config.yaml")
    return seg, cfg


def pooled(logs: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """One log of every segment of ``logs``."""
    keys = SegmentLog.COLUMNS
    return {k: torch.cat([log[k] for log in logs]) for k in keys}


def tracked_mask(seg, params: GateParams) -> torch.Tensor:
    """The log's tracked segments under ``params``' success test (Eq 11 for the ``ahc`` rule; a
    ``wtw`` run's log lacks WTW's kernels, so there its verdicts count, where the gate was off)."""
    means, fell, _ = SegmentLog.as_means(seg)
    if params.rule == "wtw":
        if params.in_success:
            raise ValueError("a wtw run with the energy gate on: its log cannot tell tracked from won")
        return seg["won"] > 0
    return tracked(means, fell, params)


def fit_power(seg, mask, gravity: float) -> tuple[float, float, float]:
    """(a, b, c) of P / (m g) ≈ a + b |v_x| + c |ω_z| over the masked segments."""
    y = (seg["power"][mask] / (seg["total_mass"][mask] * gravity)).double()
    x = torch.stack([torch.ones_like(y), seg["abs_vx"][mask].double(), seg["abs_wz"][mask].double()], 1)
    coef = torch.linalg.lstsq(x, y[:, None]).solution.squeeze(1)
    a, b, c = (float(v) for v in coef)
    return a, b, c


def band_thresholds(stat: torch.Tensor, band: torch.Tensor, n_bands: int, share: float, min_n: int) -> list:
    """γ_en per band: the ``share`` quantile of ``stat`` in each band with at least ``min_n``
    values; the others take the nearest such band's (the lower one on a tie)."""
    counts = [int((band == b).sum()) for b in range(n_bands)]
    full = [b for b in range(n_bands) if counts[b] >= max(min_n, 1)]
    if not full:
        raise ValueError(f"no |v_x| band has {min_n} tracked segments: too few to calibrate from")
    q = {b: float(torch.quantile(stat[band == b], share)) for b in full}
    return [q[min(full, key=lambda f: (abs(f - b), f))] for b in range(n_bands)]


def rejected_by_band(seg, params: GateParams, mask: torch.Tensor, bands) -> list[tuple[int, float]]:
    """Per |v_x| band of ``bands`` (lower edges): (segments of ``mask``, the share of them the gate
    of ``params`` rejects), by :func:`decide` on the log's segments."""
    means, fell, mass = SegmentLog.as_means(seg)
    win = decide(means, fell, params, total_mass=mass)
    band = band_index(means[:, ABS_VX], torch.tensor(tuple(bands), dtype=torch.float64))
    out = []
    for b in range(len(bands)):
        sel = mask & (band == b)
        n = int(sel.sum())
        out.append((n, float((~win[sel]).double().mean()) if n else float("nan")))
    return out


def calibrate(seg, gate: GateParams, share: float, *, statistic: str, bands, min_segments: int) -> dict:
    """The proposal for ``statistic`` and ``bands`` at ``share`` from the log ``seg`` of runs
    trained with ``gate`` (their GateParams), and what it and ``gate`` reject per band."""
    m = tracked_mask(seg, gate)
    n = int(m.sum())
    if n < 10:
        raise ValueError(f"{n} tracked segments in the log: too few to calibrate from")
    a, b, c = fit_power(seg, m, gate.gravity)
    if statistic == "segment":
        if not b > 0:
            raise ValueError(
                f"power does not grow with speed in this log (b = {b:.3g}): calibrate from a trained policy"
            )
        lambda_x, lambda_z, epsilon = 1.0, max(c / b, 0.0), max(a / b, 1e-3)
    else:
        lambda_x, lambda_z, epsilon = gate.lambda_x, gate.lambda_z, gate.epsilon
    base = dataclasses.replace(
        gate,
        statistic=statistic,
        bands=tuple(bands),
        gamma_en=(0.5,) * len(bands),
        in_success=True,
        lambda_x=lambda_x,
        lambda_z=lambda_z,
        epsilon=epsilon,
    )
    means, _, mass = SegmentLog.as_means(seg)
    stat = energy_statistic(means, base, mass)
    band = band_index(means[:, ABS_VX], torch.tensor(base.bands, dtype=torch.float64))
    gamma = band_thresholds(stat[m], band[m], len(bands), share, min_segments)
    proposed = dataclasses.replace(base, gamma_en=tuple(gamma), threshold="fixed")
    current = dataclasses.replace(gate, in_success=True)
    power = seg["power"]
    rows = []
    for i, ((k, rej_cur), (_, rej_new)) in enumerate(
        zip(rejected_by_band(seg, current, m, bands), rejected_by_band(seg, proposed, m, bands), strict=True)
    ):
        sel = m & (band == i)
        hi = f"{bands[i + 1]:g}" if i + 1 < len(bands) else ""
        q = (
            torch.quantile(stat[sel], torch.tensor([0.1, 0.5, 0.9], dtype=torch.float64)).tolist()
            if k
            else []
        )
        rows.append(
            {
                "band": f"{bands[i]:g}-{hi}",
                "n": k,
                "power_w_median": float(power[sel].median()) if k else float("nan"),
                "statistic_q10_q50_q90": q,
                "gamma_en": gamma[i],
                "rejected_current": rej_cur,
                "rejected_proposed": rej_new,
            }
        )
    return {
        "tracked": n,
        "segments": int(power.numel()),
        "fit": {"a": a, "b": b, "c": c},
        "proposed": proposed,
        "current": current,
        "bands": rows,
    }


def _parse(argv):
    p = argparse.ArgumentParser(
        prog="python -m ahc.eval.gate_calibration", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("runs", nargs="+", type=pathlib.Path, help="run folders with segments.pt (pooled)")
    p.add_argument("--share", type=float, help="the share of each band's tracked segments to reject")
    p.add_argument("--statistic", choices=("segment", "step_mean"), help="the energy statistic to calibrate")
    return p.parse_args(argv)


def proposal_overrides(out: dict) -> str:
    """The proposal as `ahc train` overrides."""
    p = out["proposed"]
    gamma = ",".join(f"{g:.3f}" for g in p.gamma_en)
    return (
        f"gate.threshold=fixed gate.statistic={p.statistic} gate.lambda_x={p.lambda_x:.3g} "
        f"gate.lambda_z={p.lambda_z:.3g} gate.epsilon={p.epsilon:.3g} gate.gamma_en=[{gamma}]"
    )


def main(argv: list[str] | None = None) -> int:
    from rich.console import Console
    from rich.table import Table

    args = _parse(argv)
    console = Console()
    try:
        for run in args.runs:
            if not (run / "segments.pt").is_file():
                raise AhcError(f"{run}: no segments.pt (train with gate.log_segments > 0, then checkpoint)")
        defaults = compose().gate
        share = float(defaults.reject_share) if args.share is None else args.share
        if not 0.0 < share < 1.0:
            raise AhcError(f"--share={share:g}: must be in (0, 1)")
        loaded = [load(run) for run in args.runs]
        params = [GateParams.from_cfg(cfg) for _, cfg in loaded]
        if len({(p.rule, p.gamma_v, p.gamma_w, p.sigma_x, p.sigma_z) for p in params}) > 1:
            raise AhcError("the runs were trained with different success tests: calibrate them apart")
        out = calibrate(
            pooled([seg for seg, _ in loaded]),
            params[0],
            share,
            statistic=args.statistic or str(defaults.statistic),
            bands=[float(b) for b in defaults.bands],
            min_segments=int(defaults.follow.min_segments),
        )
    except (AhcError, ValueError, OSError, KeyError) as e:
        console.print(f"error: {e}", markup=False, highlight=False)
        return 2
    f, cur, new = out["fit"], out["current"], out["proposed"]
    console.print(
        f"{out['tracked']} tracked of {out['segments']} logged segments; "
        f"P/(m g) ≈ {f['a']:.3f} + {f['b']:.3f}|v_x| + {f['c']:.3f}|ω_z|"
    )
    console.print(
        f"the runs' gate: {cur.statistic}, λ_x={cur.lambda_x:.3g} λ_z={cur.lambda_z:.3g} ε={cur.epsilon:.3g} "
        f"γ_en={'/'.join(f'{g:.3g}' for g in cur.gamma_en)}"
    )
    console.print(
        f"proposed: {new.statistic}, λ_x={new.lambda_x:.3g} λ_z={new.lambda_z:.3g} ε={new.epsilon:.3g}, "
        f"γ_en per band at a share of {share:g}"
    )
    t = Table(title="tracked segments by measured |v_x|: the energy statistic and the rejected share")
    for col in ("|v_x| (m/s)", "n", "median P (W)", "q10 / q50 / q90", "γ_en", "runs' gate", "proposed"):
        t.add_column(col, justify="right")
    for r in out["bands"]:
        q = " / ".join(f"{v:.3f}" for v in r["statistic_q10_q50_q90"]) or "–"
        pct = lambda v: "–" if v != v else f"{v:.1%}"  # noqa: E731
        t.add_row(
            r["band"], str(r["n"]), f"{r['power_w_median']:.0f}", q, f"{r['gamma_en']:.3f}",
            pct(r["rejected_current"]), pct(r["rejected_proposed"]),
        )  # fmt: skip
    console.print(t)
    console.print(f"to use: {proposal_overrides(out)}", markup=False, highlight=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
