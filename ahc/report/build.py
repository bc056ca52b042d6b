"""`ahc report RUNS_DIR`: find runs, group them into variants, write tables, figures, report.md."""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field
from typing import cast

import pandas as pd

from ahc import preflight
from ahc.config import compose
from ahc.errors import AhcError
from ahc.report import aggregate, capacity, figures, markdown, paper, verdicts
from ahc.report.aggregate import Paired, Saving
from ahc.report.discovery import Issue, Run, find_runs, load_run
from ahc.report.settings import ReportSettings
from ahc.report.variants import UNFINISHED, Namer, Variant, compose_choices, differing_keys, group_variants

# Output names: each named after the paper's table or figure it stands for (Table II, Figs 3, 5–7).
TABLES = {
    "table2_max_payload": "max_payload",
    "max_speed_vs_payload": "max_speed",
    "tracking_rmse": "tracking",
    "energy": "energy",
}
FIGURES = ("fig3_velocity_sampling", "fig5_agility", "fig6_energy", "fig7_training")
# 8 significant digits: more than any measured quantity here carries, short enough to read.
CSV_FLOAT_FORMAT = "%.8g"


@dataclass
class Report:
    root: pathlib.Path
    out: pathlib.Path
    settings: ReportSettings
    runs: list[Run]
    used: list[Run]
    variants: list[Variant]
    differing: list[str]
    issues: list[Issue]
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    summary: pd.DataFrame = field(default_factory=pd.DataFrame)
    savings: list[Saving] = field(default_factory=list)
    # AHC against AHC reward-only (the energy test's share of the saving), where both ran.
    test_savings: list[Saving] = field(default_factory=list)
    close_power: Paired | None = None  # AHC w/o's power against WTW's (Fig 6)
    sampling: dict[str, dict] = field(default_factory=dict)
    files: list[pathlib.Path] = field(default_factory=list)


def build_report(root: str | pathlib.Path, settings: ReportSettings, *, defaults=None) -> Report:
    """Write ``root/<settings.out>/`` from every run under ``root``; never fails on a bad run.

    ``defaults`` is the default composed config (variant names leave out default values);
    composed here when not given.
    """
    root = pathlib.Path(root)
    if root.exists() and not root.is_dir():
        raise AhcError(f"{root}: a file, not a folder of runs")
    if not root.is_dir():
        raise AhcError(f"{root}: no such folder")
    out = root / settings.out
    preflight.writable(out, f"{root}: report.out={settings.out}")
    paths = find_runs(root, exclude=out)
    if not paths:
        raise AhcError(f"{root}: no runs found (a run is a folder with .hydra/config.yaml and metrics.csv)")
    issues: list[Issue] = []
    runs = [load_run(p, root, settings, issues) for p in paths]
    used = [r for r in runs if r.metrics is not None]
    if not used:
        # As with no runs at all: nothing to report, and no report folder of empty tables.
        first = issues[0] if issues else None
        why = f": {first.run}: {first.reason}" if first else ""
        raise AhcError(f"{root}: none of its {len(runs)} run(s) is readable{why}")
    namer = _namer(settings, defaults)
    variants = group_variants(used, namer, split_unfinished=settings.require_complete)
    differing = _differing(variants)
    rep = Report(root, out, settings, runs, used, variants, differing, issues)
    out.mkdir(parents=True, exist_ok=True)

    for name, proto in TABLES.items():
        rep.tables[name] = aggregate.protocol_table(
            variants, proto, settings.failure_fraction, settings.moving_speed
        )
    rep.tables["energy"] = aggregate.add_gate_saving(
        rep.tables["energy"], variants, settings.tracked_fraction
    )
    rep.tables["training"] = aggregate.training_table(variants, settings.reward_column, settings.area_column)
    rep.tables["payload_stages"] = aggregate.payload_stages(variants)
    runs_capacity, rep.tables["failure_modes"] = capacity.run_tables(variants, settings)
    rep.tables["capacity"] = capacity.variant_table(runs_capacity)
    rep.tables["capacity_runs"] = runs_capacity
    rep.savings = aggregate.gate_savings(rep.tables["energy"], variants, settings.energy_speeds)
    rep.test_savings = aggregate.gate_savings(
        rep.tables["energy"], variants, settings.energy_speeds, gate="reward_only"
    )
    rep.close_power = aggregate.close_power(
        rep.tables["energy"], paper.AHC_WO, paper.WTW, settings.energy_speeds, settings.tracked_fraction
    )
    rep.summary = _summary(rep)
    for v in variants:
        hm = aggregate.sampling_heatmap(v)
        if hm is not None:
            rep.sampling[v.name] = aggregate.sampling_summary(hm)
            for run_name in hm.other_grid:
                issues.append(Issue(run_name, "fig3", f"a different v_x grid from {v.name}'s other runs"))

    for name, table in rep.tables.items():
        rep.files.append(_csv(table, out / f"{name}.csv"))
    rep.files.append(_csv(rep.summary, out / "summary.csv"))
    rep.files.append(_csv(verdicts.table(rep), out / "claims.csv"))
    dpi = settings.dpi
    figures.fig3_velocity_sampling(variants, out / f"{FIGURES[0]}.png", dpi)
    figures.fig5_agility(
        variants,
        rep.tables["max_speed_vs_payload"],
        rep.tables["tracking_rmse"],
        out / f"{FIGURES[1]}.png",
        dpi,
        settings.moving_speed,
    )
    figures.fig6_energy(
        variants, rep.tables["energy"], settings.energy_speeds, out / f"{FIGURES[2]}.png", dpi
    )
    figures.fig7_training(variants, rep.tables["training"], out / f"{FIGURES[3]}.png", dpi)
    rep.files += [out / f"{f}.png" for f in FIGURES]
    md = out / "report.md"
    rep.files.append(md)
    md.write_text(markdown.render(rep))
    return rep


def _namer(settings: ReportSettings, defaults) -> Namer:
    if defaults is None:
        defaults = compose([], check=False)
    return Namer(defaults, compose_choices([]), settings.ignore_keys)


def _differing(variants: list[Variant]) -> list[str]:
    # "(unfinished)" is in the variants' names; a settings column of it would say it twice.
    return [k for k in differing_keys([v.canon for v in variants]) if k != UNFINISHED]


def _csv(df: pd.DataFrame, path: pathlib.Path) -> pathlib.Path:
    df.to_csv(path, index=False, float_format=CSV_FLOAT_FORMAT)
    return path


def _at(table: pd.DataFrame, name: str, col: str, **where) -> float:
    t = aggregate.cell(table, name, **where)
    return float(t[col].iloc[0]) if len(t) and not t["failed"].iloc[0] else math.nan


def _summary(rep: Report) -> pd.DataFrame:
    """One row per variant: the headline numbers report.md sets beside the paper's."""
    s = rep.settings
    rows = []
    cond = {"vx_cmd": paper.REAL_ROBOT_VX_CMD, "payload_kg": paper.REAL_ROBOT_PAYLOAD_KG}
    for v in rep.variants:
        caps = aggregate.run_capacities(v, s.failure_fraction, s.moving_speed)
        cap = pd.Series([c.kg for c in caps], dtype=float)
        t2 = rep.tables["table2_max_payload"]
        t2v = t2[t2["variant"] == v.name] if len(t2) else t2
        # A variant holds only runs whose metrics loaded.
        last = pd.DataFrame(
            [cast(pd.DataFrame, r.metrics).iloc[-1][[s.reward_column, s.area_column]] for r in v.runs]
        )
        saving = next((sv for sv in rep.savings if sv.variant == v.name), None)
        rows.append(
            {
                "variant": v.name,
                "n_runs": len(v.runs),
                "seeds": " ".join(map(str, v.seeds)),
                "evaluated_runs": v.evaluated,
                "sim_max_payload_kg_mean": cap.mean() if len(cap) else math.nan,
                "sim_max_payload_kg_std": cap.std(ddof=1) if len(cap) > 1 else math.nan,
                "sim_max_payload_lower_bound": any(c.lower_bound for c in caps),
                "sim_max_payload_runs": len(caps),
                "sim_max_payload_bound_runs": sum(c.lower_bound for c in caps),
                "table2_capacity_kg": aggregate.capacity(t2v) if len(t2v) else math.nan,
                "table2_capacity_lower_bound": bool(len(t2v)) and not t2v["failed"].astype(bool).any(),
                "power_vs_gate_off_avg_pct": saving.average_pct if saving else math.nan,
                "power_vs_gate_off_peak_pct": saving.peak_pct if saving else math.nan,
                "real_robot_condition_rmse": _at(rep.tables["tracking_rmse"], v.name, "rmse_mean", **cond),
                "real_robot_condition_mean_speed": _at(
                    rep.tables["energy"], v.name, "mean_speed_mean", **cond
                ),
                "final_reward_mean": last[s.reward_column].mean(),
                "final_reward_std": last[s.reward_column].std(ddof=1),
                "final_command_area_mean": last[s.area_column].mean(),
                "final_command_area_std": last[s.area_column].std(ddof=1),
            }
        )
    return pd.DataFrame(rows)


def print_summary(rep: Report, console=None) -> None:
    """The rich terminal summary: variants with their headline numbers, then what was skipped."""
    from rich import box
    from rich.console import Console
    from rich.table import Table

    console = console or Console()
    t = Table(
        title=f"ahc report: {rep.root}",
        title_justify="left",
        box=box.SIMPLE_HEAD,
        caption="eval: runs evaluated; max payload (kg): simulated capacity from max_speed; Table II (kg): "
        "capacity at 1 m/s; power: vs the same variant without the gate; area: final command area",
        caption_justify="left",
    )
    t.add_column("variant", overflow="fold")
    for col in ("eval", "iters", "max payload", "Table II", "power", "area"):
        t.add_column(col, justify="right", no_wrap=True)
    summary = rep.summary.set_index("variant") if len(rep.summary) else pd.DataFrame()
    for v in rep.variants:
        row = summary.loc[v.name]
        t.add_row(
            v.name,
            f"{int(row['evaluated_runs'])}/{len(v.runs)}",
            markdown.span([r.iterations for r in v.runs]),
            markdown.capacity_text(rep, v.name, "sim"),
            markdown.capacity_text(rep, v.name, "table2"),
            markdown.pm(row["power_vs_gate_off_avg_pct"], None, "+.1f", " %"),
            markdown.pm(row["final_command_area_mean"], row["final_command_area_std"], ".1f"),
        )
    console.print(t)
    if rep.issues:
        s = Table(title=f"skipped or incomplete: {markdown.skip_counts(rep)}", title_justify="left")
        for col in ("run", "left out", "reason"):
            s.add_column(col, overflow="fold")
        for i in rep.issues:
            s.add_row(i.run, markdown.SCOPE_LABELS.get(i.scope, i.scope), i.reason)
        console.print(s)
    console.print(f"wrote {len(rep.files)} files to {rep.out}/ (open report.md)")
