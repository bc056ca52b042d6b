"""The report's payload capacities per run and per variant, and the trials per failure mode.

Each run's figures are ``ahc eval``'s (§9 of `docs/design.md`), how seeds combine: §10.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ahc.eval import failures
from ahc.eval.capacity import run_capacity
from ahc.report.variants import Variant

PROTOCOLS = ("max_speed", "max_payload")
RUN_COLUMNS = [
    "variant", "run", "seed", "protocol", "carried_speed", "n_trials", "grid_min_kg", "grid_max_kg",
    "heaviest_kg", "heaviest_lower_bound", "floor_kg", "first_failed_kg", "p50_kg", "p50_lo_kg", "p50_hi_kg",
    "p50_status", "level", "resamples", "torque_recorded",
]  # fmt: skip
VARIANT_COLUMNS = [
    "variant", "protocol", "carried_speed", "n_runs", "heaviest_kg_mean", "heaviest_kg_std",
    "heaviest_bound_runs", "p50_kg_mean", "p50_kg_std", "p50_runs", "p50_above_runs",
    "p50_below_runs", "p50_undefined_runs",
]  # fmt: skip
MODE_COLUMNS = ["variant", "run", "protocol", "where", failures.NONE, *dict.fromkeys(
    m for p in PROTOCOLS for m in failures.MODES[p])]  # fmt: skip


def _speeds(protocol: str, settings) -> list[float]:
    """max_speed: the carried speeds, report.moving_speed first; the course has none (nan)."""
    if protocol != "max_speed":
        return [math.nan]
    return list(dict.fromkeys([settings.moving_speed, *settings.carried_speeds]))


def run_tables(variants: list[Variant], settings) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(capacity per run and carried speed, failure modes per run at report.moving_speed)."""
    rows, modes = [], []
    for v in variants:
        for run in v.runs:
            for protocol in PROTOCOLS:
                if protocol not in run.eval:
                    continue
                df = run.eval[protocol]
                grid = np.unique(df["payload_kg"].to_numpy(dtype=float))
                # What a failure at the lightest payload counts as: one grid step below it, ≥ 0.
                floor = max(grid[0] - (grid[1] - grid[0] if len(grid) > 1 else 0.0), 0.0)
                for speed in _speeds(protocol, settings):
                    moving = settings.moving_speed if math.isnan(speed) else speed
                    c = run_capacity(
                        protocol, df, moving_speed=moving, failure_fraction=settings.failure_fraction,
                        boot=settings.boot,
                    )  # fmt: skip
                    f = c["fifty"]
                    rows.append(
                        {
                            "variant": v.name, "run": run.name, "seed": run.seed, "protocol": protocol,
                            "carried_speed": speed, "n_trials": len(df), "grid_min_kg": f.grid[0],
                            "grid_max_kg": f.grid[1],
                            "heaviest_kg": math.nan if c["kg"] is None else c["kg"],
                            "heaviest_lower_bound": c["lower_bound"], "floor_kg": floor,
                            "first_failed_kg": math.nan if c["first_failed_kg"] is None else c["first_failed_kg"],
                            "p50_kg": f.kg, "p50_lo_kg": f.lo, "p50_hi_kg": f.hi, "p50_status": f.status,
                            "level": f.level, "resamples": f.resamples,
                            "torque_recorded": "torque_limited" in df.columns,
                        }
                    )  # fmt: skip
                    if speed == settings.moving_speed or math.isnan(speed):
                        for where, counts in (
                            ("grid", c["failure_modes"]),
                            ("first_failed", c["failure_modes_at_first_failed"]),
                        ):
                            modes.append({"variant": v.name, "run": run.name, "protocol": protocol,
                                          "where": where, **counts})  # fmt: skip
    runs = pd.DataFrame(rows, columns=RUN_COLUMNS)
    # A mode a protocol does not have (slow on the course) is blank, not 0.
    return runs, pd.DataFrame(modes, columns=MODE_COLUMNS)


def variant_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Mean ± std over the seeds of each variant (module docstring for the bounds)."""
    if runs.empty:
        return pd.DataFrame(columns=VARIANT_COLUMNS)
    out = []
    keys = ["variant", "protocol", "carried_speed"]
    for (name, protocol, speed), g in runs.groupby(keys, sort=False, dropna=False):
        heaviest = g.heaviest_kg.fillna(g.floor_kg)
        p50 = np.where(
            g.p50_status == "above", g.grid_max_kg, np.where(g.p50_status == "below", g.grid_min_kg, g.p50_kg)
        )
        p50 = pd.Series(p50, dtype=float)
        out.append(
            {
                "variant": name, "protocol": protocol, "carried_speed": speed, "n_runs": len(g),
                "heaviest_kg_mean": heaviest.mean(), "heaviest_kg_std": heaviest.std(ddof=1),
                "heaviest_bound_runs": int(g.heaviest_lower_bound.sum()),
                "p50_kg_mean": p50.mean(), "p50_kg_std": p50.std(ddof=1), "p50_runs": int(p50.notna().sum()),
                "p50_above_runs": int((g.p50_status == "above").sum()),
                "p50_below_runs": int((g.p50_status == "below").sum()),
                "p50_undefined_runs": int((g.p50_status == "not_increasing").sum()),
            }
        )  # fmt: skip
    return pd.DataFrame(out, columns=VARIANT_COLUMNS)
