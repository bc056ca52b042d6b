"""Terminal summaries of the protocols: one rich table each, means over trials per condition."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence

from omegaconf import DictConfig

from ahc.eval import failures
from ahc.eval.capacity import heaviest


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    vals = [v for v in values if math.isfinite(v)]
    if not vals:
        return math.nan, math.nan
    m = sum(vals) / len(vals)
    return m, math.sqrt(sum((v - m) ** 2 for v in vals) / len(vals))


def _ms(values: Sequence[float], digits: int = 2) -> str:
    m, s = _mean_std(values)
    return "—" if math.isnan(m) else f"{m:.{digits}f} ± {s:.{digits}f}"


def _group(rows: Sequence[dict], keys: Sequence[str]) -> dict[tuple, list[dict]]:
    out: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        out[tuple(r[k] for k in keys)].append(r)
    return out


# The two payload capacities, one definition each, named alike in `ahc eval`'s tables, eval.json
# (`max_payload_kg`) and `ahc report`.
CAPACITY_NAMES = {
    "max_speed": "max payload (Fig 5)",
    "max_payload": "payload capacity at 1 m/s (Table II)",
}


def trial_failed(name: str, rows: Sequence[dict], moving_speed: float) -> list[bool]:
    """Per trial, whether it did not carry its payload (:mod:`ahc.eval.failures`): max_speed:
    held a joint at its torque limit, fell, or its best sustained speed stayed under
    ``moving_speed`` (standing under a load is not carrying it); max_payload: it failed the
    course."""
    return failures.failed(name, failures.columns(rows), moving_speed).tolist()


def capacity(rows: Sequence[dict], name: str, failure_fraction: float, moving_speed: float) -> float | None:
    """The heaviest payload listed such that it and every lighter one failed in at most
    ``failure_fraction`` of their trials (None when the lightest already failed)."""
    return heaviest([r["payload_kg"] for r in rows], trial_failed(name, rows, moving_speed), failure_fraction)


def capacity_text(rows: Sequence[dict], name: str, failure_fraction: float, moving_speed: float) -> str:
    cap = capacity(rows, name, failure_fraction, moving_speed)
    lightest = min(r["payload_kg"] for r in rows)
    return (
        f"{CAPACITY_NAMES[name]}: {f'{cap:g} kg' if cap is not None else f'none (fails at {lightest:g} kg)'}"
    )


def fifty_text(f, unit: str = " kg") -> str:
    """A :class:`~ahc.eval.capacity.Fifty` as text: ``23.4 kg [22.9, 23.8]``, or where the
    trials put it (above or below the grid, separated)."""
    lo, hi = f.grid

    def kg(v: float) -> str:
        return "–" if math.isnan(v) else ("∞" if v > 0 else "−∞") if math.isinf(v) else f"{v:.1f}"

    if f.status == "above":
        return f"> {hi:g}{unit} (no failure in the grid)"
    if f.status == "below":
        return f"< {lo:g}{unit} (every trial failed)"
    if f.status == "not_increasing":
        return "– (failures do not grow with the payload)"
    text = f"{f.kg:.1f}{unit} [{kg(f.lo)}, {kg(f.hi)}]"
    if f.status == "separated":
        text += " (separated)"
    if not lo <= f.kg <= hi:
        text += " (extrapolated beyond the grid)"
    return text


def print_table(
    console, name: str, rows: Sequence[dict], pcfg: DictConfig, wall_s: float, report: DictConfig
) -> None:
    """``report``: the run's ``report`` group (``failure_fraction``, ``moving_speed``), which
    defines a failed condition here as in ``ahc report``."""
    from rich.table import Table

    frac, moving = float(report.failure_fraction), float(report.moving_speed)
    k = 1 + max((r["trial"] for r in rows), default=0)
    title = f"{name}: means ± std over {k} trials ({wall_s:.1f} s)"
    table = Table(title=title, title_justify="left", min_width=len(title))
    if name == "max_speed":
        for col in ("payload (kg)", "max speed (m/s)", "falls", "torque limit", "not carried"):
            table.add_column(col, justify="right")
        for p, g in _collapse_failed_tail(rows, lambda g: sum(trial_failed(name, g, moving)) == len(g)):
            failed = sum(trial_failed(name, g, moving))
            table.add_row(
                p,
                _ms([r["max_speed"] for r in g]),
                _falls(g, "fell"),
                _falls(g, "torque_limited"),
                f"{failed}/{len(g)}",
            )
        table.caption = capacity_text(rows, name, frac, moving)
    elif name == "tracking":
        payloads = sorted({r["payload_kg"] for r in rows})
        table.add_column("v_x cmd (m/s)", justify="right")
        for p in payloads:
            table.add_column(f"RMSE {p:g} kg", justify="right")
        groups = _group(rows, ["vx_cmd", "payload_kg"])
        for v in sorted({r["vx_cmd"] for r in rows}):
            cells = []
            for p in payloads:
                g = groups[(v, p)]
                m, _ = _mean_std([r["rmse"] for r in _standing(g)])
                falls = sum(r["fell"] for r in g)
                shown = "×" if _fell(g, frac) else "—" if math.isnan(m) else f"{m:.2f}"
                cells.append(shown + (f" ({falls}✗)" if falls else ""))
            table.add_row(f"{v:g}", *cells)
        table.caption = _fell_caption(frac)
    elif name == "energy":
        for col in ("v_x cmd (m/s)", "payload (kg)", "power (W)", "CoT", "mean speed (m/s)", "falls"):
            table.add_column(col, justify="right")
        for (v, p), g in sorted(_group(rows, ["vx_cmd", "payload_kg"]).items()):
            ok = _standing(g)
            cells = (
                ["×"] * 3
                if _fell(g, frac)
                else [
                    _ms([r["power_w"] for r in ok], 0),
                    _ms([r["cot"] for r in ok]),
                    _ms([r["mean_speed"] for r in ok]),
                ]
            )
            table.add_row(f"{v:g}", f"{p:g}", *cells, _falls(g, "fell"))
        table.caption = _fell_caption(frac)
    elif name == "max_payload":
        for col in ("payload (kg)", "mean speed (m/s)", "failures", "torque limit", "carried"):
            table.add_column(col, justify="right")
        for p, g in _collapse_failed_tail(rows, lambda g: all(r["failed"] for r in g)):
            failed_share = sum(r["failed"] for r in g) / len(g)
            table.add_row(
                p,
                _ms([r["mean_speed"] for r in g]),
                _falls(g, "failed"),
                _falls(g, "torque_limited"),
                "✓" if failed_share <= frac else "×",
            )
        table.caption = capacity_text(rows, name, frac, moving)
    console.print(table)


def _collapse_failed_tail(rows: Sequence[dict], all_failed) -> list[tuple[str, list[dict]]]:
    """(payload label, trials) per payload, the payloads above the first one where every trial
    failed merged into one row ("19–60"): a 0–60 kg grid is mostly such rows, and they say
    one thing."""
    items = sorted(_group(rows, ["payload_kg"]).items())
    cut = len(items)
    while cut > 0 and all_failed(items[cut - 1][1]):
        cut -= 1
    shown = [(f"{p:g}", g) for (p,), g in items[: cut + 1]]
    rest = items[cut + 1 :]
    if len(rest) == 1:
        shown.append((f"{rest[0][0][0]:g}", rest[0][1]))
    elif rest:
        shown.append((f"{rest[0][0][0]:g}–{rest[-1][0][0]:g}", [r for _, g in rest for r in g]))
    return shown


def _standing(group: Sequence[dict]) -> list[dict]:
    """The trials that did not fall: what a condition's means are over, as in ``ahc report``."""
    return [r for r in group if not r["fell"]]


def _fell(group: Sequence[dict], failure_fraction: float) -> bool:
    """A failed condition: more than ``failure_fraction`` of its trials fell (``ahc report``'s ×)."""
    return sum(r["fell"] for r in group) / len(group) > failure_fraction


def _fell_caption(failure_fraction: float) -> str:
    return f"means over the trials that did not fall; × where more than {failure_fraction:.0%} fell"


def _falls(group: Sequence[dict], key: str) -> str:
    return f"{sum(r[key] for r in group)}/{len(group)}"
