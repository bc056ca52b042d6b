"""report.md: every table and figure of the report beside what the paper reports."""

from __future__ import annotations

import math

import pandas as pd

from ahc.eval.capacity import Fifty
from ahc.eval.failures import MODES, NONE, UNRECORDED
from ahc.eval.summary import CAPACITY_NAMES, fifty_text
from ahc.report import aggregate, paper, verdicts

SCOPE_LABELS = {
    "run": "whole run",
    "job": "(failed job)",
    "partial": "nothing (unfinished run)",
    "training": "part of its training curves",
    "fig3": "its Fig 3 data",
    "eval": "its eval results",
}


def pm(mean, std, fmt: str = ".2f", unit: str = "") -> str:
    """``mean ± std`` (std left out when nan, one seed); ``–`` when there is no value."""
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "–"
    text = f"{mean:{fmt}}"
    if std is not None and not (isinstance(std, float) and math.isnan(std)):
        text += f" ± {std:{fmt}}"
    return text + unit


def _machines(rep) -> list[str]:
    """Where each run ran and from which code (its machine.txt), where the runs say."""
    runs = [(v.name, r) for v in rep.variants for r in v.runs]
    if not any(r.machine for _, r in runs):
        return []
    rows = [
        [r.name, name, ", ".join(r.machine.gpus) or "–", ", ".join(r.machine.commits) or "–"]
        if r.machine
        else [r.name, name, "–", "–"]
        for name, r in runs
    ]
    return [
        "Where each run ran: the GPUs and commits its calls wrote to its `machine.txt`, in order.",
        "",
        _table(["run", "variant", "GPU", "commits"], rows),
        "",
    ]


def _table(header: list[str], rows: list[list[str]]) -> str:
    esc = lambda s: str(s).replace("|", "\\|")  # noqa: E731
    lines = ["| " + " | ".join(map(esc, header)) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(map(esc, r)) + " |" for r in rows]
    return "\n".join(lines)


def _wide(
    table: pd.DataFrame, metric: str, names: list[str], fmt: str = ".2f"
) -> tuple[list[str], list[list[str]]]:
    """Variants × payloads: ``mean ± std`` per cell, × where the condition failed. Of the
    heaviest payloads that every variant failed only the first is shown (the CSV has them all):
    a grid that goes past every policy's failure would end in a block of ×."""
    payloads = sorted(set(table["payload_kg"]))
    shown = table[table["variant"].isin(names)]
    all_failed = shown.groupby("payload_kg")["failed"].all()
    while len(payloads) > 1 and all_failed.get(payloads[-1], False) and all_failed.get(payloads[-2], False):
        payloads.pop()
    rows = []
    for name in names:
        t = table[table["variant"] == name].set_index("payload_kg")
        cells = []
        for p in payloads:
            if p not in t.index:
                cells.append("")
            elif t.loc[p, "failed"]:
                cells.append("×")
            else:
                cells.append(pm(t.loc[p, f"{metric}_mean"], t.loc[p, f"{metric}_std"], fmt))
        rows.append([name, *cells])
    return ["variant", *(f"{p:g} kg" for p in payloads)], rows


def render(rep) -> str:
    """The markdown text of report ``rep`` (an :class:`ahc.report.build.Report`)."""
    s, names = rep.settings, [v.name for v in rep.variants]
    summary = rep.summary.set_index("variant") if len(rep.summary) else pd.DataFrame()
    out = [
        f"# ahc report: `{rep.root}`",
        "",
        f"{len(rep.used)} run(s) in {len(rep.variants)} variant(s); {skip_counts(rep)}. "
        "Numbers are mean ± std over seeds (sample std; none with one seed) of per-run means; "
        "a run's metric is the mean over its trials that did not fail. "
        f"× marks a failure: more than {s.failure_fraction:.0%} of the trials failed "
        "(`report.failure_fraction`): fell (max_speed: fell or never sustained `report.moving_speed`; "
        "max_payload: did not finish the course). The paper's simulated numbers average 100 trials.",
        "",
        "## Runs",
        "",
        _table(
            ["variant", "settings", "runs", "seeds", "iterations", "evaluated"],
            [
                [
                    v.name,
                    ", ".join(f"{k}={v.identity[k]}" for k in rep.differing) or "–",
                    str(len(v.runs)),
                    ", ".join(map(str, v.seeds)),
                    span([r.iterations for r in v.runs]),
                    f"{v.evaluated}/{len(v.runs)}",
                ]
                for v in rep.variants
            ],
        ),
        "",
    ]
    out += _machines(rep)
    if rep.issues:
        out += [
            "## Skipped or incomplete",
            "",
            _table(
                ["run", "left out", "reason"],
                [[i.run, SCOPE_LABELS.get(i.scope, i.scope), i.reason] for i in rep.issues],
            ),
            "",
        ]
    out += _headline(rep, summary)
    out += _claims(rep)
    out += _fig3(rep)
    out += _fig5(rep, names)
    out += _table2(rep, names)
    out += _capacities(rep)
    out += _fig6(rep)
    out += _fig7(rep, summary)
    out += _table1(rep)
    out += [
        "## Files",
        "",
        *(f"- [`{f.name}`]({f.name})" for f in rep.files if f.name != "report.md"),
        "",
    ]
    return "\n".join(out)


def skip_counts(rep) -> str:
    """How many runs were left out whole and how many in part, counted by run (one run can
    have several entries in the "Skipped or incomplete" table)."""
    whole = {i.run for i in rep.issues if i.scope == "run"}
    part = {i.run for i in rep.issues} - whole
    return f"{len(whole)} run(s) skipped, {len(part)} with parts left out or unfinished"


def span(values: list[int]) -> str:
    if not values:
        return "–"
    lo, hi = min(values), max(values)
    return f"{lo}" if lo == hi else f"{lo}–{hi}"


def _get(summary: pd.DataFrame, name: str, col: str) -> float:
    return float(summary.loc[name, col]) if name in summary.index and col in summary.columns else math.nan


def _real_robot_failures(rep, name: str) -> float | None:
    """The failure rate of the real-robot condition's tracking cell where it was evaluated and
    failed (×); None where it was not evaluated or not failed."""
    cond = {"vx_cmd": paper.REAL_ROBOT_VX_CMD, "payload_kg": paper.REAL_ROBOT_PAYLOAD_KG}
    cell = aggregate.cell(rep.tables["tracking_rmse"], name, **cond)
    return float(cell["failure_rate"].iloc[0]) if len(cell) and bool(cell["failed"].iloc[0]) else None


def _headline(rep, summary) -> list[str]:
    rows = []
    for name in (paper.AHC, paper.WTW):
        ours = capacity_text(rep, name, "sim", " kg", note=True)
        rows.append(
            [
                f"{CAPACITY_NAMES['max_speed']}, {name} (simulation)",
                f"{paper.SIM_MAX_PAYLOAD_KG[name]:g} kg",
                ours,
            ]
        )
    saving = next((sv for sv in rep.savings if sv.variant == paper.AHC and sv.baseline == paper.AHC_WO), None)
    rows.append(
        [
            "average power, AHC vs AHC w/o (Fig 6)",
            f"{paper.POWER_SAVING_AVG_PCT:+.1f} %",
            f"{saving.average_pct:+.1f} % over {saving.n_conditions} conditions"
            if saving
            else "– (needs AHC and AHC w/o energy results)",
        ]
    )
    rows.append(
        [
            "largest power saving, AHC vs AHC w/o",
            f"{paper.POWER_SAVING_PEAK_PCT:+.2f} %",
            f"{saving.peak_pct:+.1f} %" if saving else "–",
        ]
    )
    speeds = rep.tables["max_speed_vs_payload"]
    faster = aggregate.paired(speeds, paper.AHC, paper.WTW, "max_speed_mean", ["payload_kg"])
    both = len(speeds) and {paper.AHC, paper.WTW} <= set(speeds["variant"])
    rows.append(
        [
            "max speed (Fig 5), AHC vs WTW",
            "AHC faster at every payload",
            f"AHC faster at {faster.n_a_higher} of {faster.n_conditions} payloads both carried, "
            f"by {faster.mean_difference:+.2f} m/s on average"
            if faster
            else "– (no payload that both carried)"
            if both
            else "– (needs AHC and WTW max-speed results)",
        ]
    )
    close = rep.close_power
    rows.append(
        [
            "average power, AHC w/o vs WTW (Fig 6)",
            "close (the saving comes from the gate)",
            f"{close.mean_difference:+.1f} % over {close.n_conditions} conditions" if close else "–",
        ]
    )
    # _get reads nan for a variant that was not run, and pm writes nan as "–".
    area = [
        pm(_get(summary, n, "final_command_area_mean"), _get(summary, n, "final_command_area_std"), ".1f")
        for n in (paper.AHC, paper.WTW)
    ]
    rows.append(
        [
            "final command area (Fig 7), AHC vs WTW",
            "AHC larger",
            f"{area[0]} vs {area[1]} m/s·rad/s" if "–" not in area else "–",
        ]
    )
    cond = f"{paper.REAL_ROBOT_VX_CMD:g} m/s command, {paper.REAL_ROBOT_PAYLOAD_KG:g} kg"
    for name in (paper.AHC, paper.WTW):
        speed = _get(summary, name, "real_robot_condition_mean_speed")
        rmse = _get(summary, name, "real_robot_condition_rmse")
        real = paper.REAL_ROBOT_MEAN_SPEED[name]
        measured: list[str] = []
        if not math.isnan(speed):
            measured.append(f"mean speed {speed:.2f} m/s")
        if not math.isnan(rmse):
            measured.append(f"RMSE {rmse:.2f} m/s")
        failed = _real_robot_failures(rep, name)
        rows.append(
            [
                f"{name} at {cond} (real robot in the paper, simulation here)",
                f"mean speed {real:.2f} m/s (so RMSE ≥ {paper.REAL_ROBOT_VX_CMD - real:.2f} m/s)",
                ", ".join(measured)
                or ("–" if name not in summary.index else "")
                or (f"× ({failed:.0%} of the tracking trials failed)" if failed is not None else "")
                or f"– (not evaluated: add {paper.REAL_ROBOT_PAYLOAD_KG:g} to eval.tracking.payloads_kg"
                f" and eval.energy.payloads_kg, {paper.REAL_ROBOT_VX_CMD:g} to eval.energy.vx_cmd)",
            ]
        )
    for name in (paper.AHC, paper.WTW):
        rows.append(
            [
                f"{CAPACITY_NAMES['max_payload']}, {name}",
                f"{verdicts.paper_table2_capacity(name):g} kg (real robot)",
                capacity_text(rep, name, "table2", " kg", note=True),
            ]
        )
    return [
        "## Headline numbers beside the paper's",
        "",
        "An RMSE is at least the mean tracking error, so the paper's mean speeds bound the RMSE it would report.",
        "",
        _table(["quantity", "paper", "this report"], rows),
        "",
    ]


def _claims(rep) -> list[str]:
    rows = [[c.claim, c.paper, c.ours, c.seeds, c.verdict] for c in verdicts.claims(rep)]
    return [
        "## The paper's claims, with verdicts",
        "",
        "By the rules docs/reproduction.md fixed before the study's first run (`claims.csv`): a "
        "difference counts when it is larger than the spread, the sum of the two variants' seed "
        "standard deviations; with fewer than two seeds of a variant there is no verdict.",
        "",
        _table(["claim (paper)", "paper", "ours", "runs", "verdict"], rows),
        "",
    ]


def capacity_text(rep, name: str, which: str, unit: str = "", note: bool = False) -> str:
    """A variant's payload capacity as text: from max_speed ("sim", mean ± std over seeds, "≥"
    when some seed never failed) or Table II ("table2", "≥" when no tested payload failed);
    "none" when the lightest fails. ``note`` says, after a "≥", how many seeds never failed."""
    summary = rep.summary.set_index("variant") if len(rep.summary) else pd.DataFrame()
    if which == "sim":
        value, std = (
            _get(summary, name, "sim_max_payload_kg_mean"),
            _get(summary, name, "sim_max_payload_kg_std"),
        )
        table = rep.tables["max_speed_vs_payload"]
    else:
        value, std = _get(summary, name, "table2_capacity_kg"), math.nan
        table = rep.tables["table2_max_payload"]
    if not math.isnan(value):
        col = "sim_max_payload_lower_bound" if which == "sim" else "table2_capacity_lower_bound"
        bound = bool(summary.loc[name, col])
        text = ("≥ " if bound else "") + pm(value, std, ".1f" if which == "sim" else ".0f", unit)
        if not (bound and note):
            return text
        # A mean over seeds of which only some never failed is a bound, but not "no failure".
        n, k = _get(summary, name, "sim_max_payload_runs"), _get(summary, name, "sim_max_payload_bound_runs")
        if which == "sim" and k < n:
            return f"{text} ({k:.0f} of {n:.0f} seeds had no failure in the tested range)"
        return f"{text} (no failure in the tested range)"
    t = table[table["variant"] == name] if len(table) else table
    return "none" if len(t) else "–"


def _fig3(rep) -> list[str]:
    notes = []
    for name, info in rep.sampling.items():
        txt = (
            f"{name}: last window's mean sampled v_x {info['mean_vx']:.2f} m/s, spread {info['evenness']:.2f}"
        )
        if info["empty"]:
            txt += f"; {info['empty']}/{info['windows']} windows had no sampled command and show the sampling distribution instead"
        notes.append(f"- {txt}.")
    return [
        "## Fig 3: sampled forward velocity over training",
        "",
        "![Fig 3](fig3_velocity_sampling.png)",
        "",
        f"**Paper:** {paper.FIGURE_CLAIMS['fig3']}",
        "",
        "**Here:** share of the commands sampled in each snapshot window (the iterations since the "
        "previous snapshot), averaged over seeds; dashed lines mark payload stage changes. "
        "Spread is the normalised entropy of the last window over the v_x columns the variant "
        "ever sampled (1 = uniform, as WTW's should become; low = focused, as AHC's frontier).",
        "",
        *(notes or ["- no curriculum snapshots."]),
        "",
    ]


def _fig5(rep, names) -> list[str]:
    ms, tr = rep.tables["max_speed_vs_payload"], rep.tables["tracking_rmse"]
    out = [
        "## Fig 5: agility under payload",
        "",
        "![Fig 5](fig5_agility.png)",
        "",
        f"**Paper:** {paper.FIGURE_CLAIMS['fig5']}",
        "",
    ]
    if len(ms):
        header, rows = _wide(ms, "max_speed", [n for n in names if n in set(ms["variant"])])
        out += ["Max forward speed (m/s), `max_speed_vs_payload.csv`:", "", _table(header, rows), ""]
    if len(tr):
        worst = tr[~tr["failed"]].sort_values("rmse_mean").groupby("variant", sort=False).tail(1)
        lines = [
            f"- {r.variant}: largest RMSE {r.rmse_mean:.2f} m/s at {r.vx_cmd:g} m/s, {r.payload_kg:g} kg"
            for r in worst.itertuples()
        ]
        out += ["Tracking RMSE per (v_x^cmd, payload): `tracking_rmse.csv`.", "", *lines, ""]
    return out


def _table2(rep, names) -> list[str]:
    t2 = rep.tables["table2_max_payload"]
    out = [
        "## Table II analogue: payload capacity",
        "",
        f"Mean speed (m/s) under a {paper.TABLE2_VX_CMD:g} m/s command, mean ± std over seeds; × where "
        "most trials failed to finish the course (`table2_max_payload.csv`). The paper's Table II was "
        "measured on the real robot; this one is simulated.",
        "",
    ]
    if len(t2):
        header, rows = _wide(t2, "mean_speed", [n for n in names if n in set(t2["variant"])])
        out += ["This report:", "", _table(header, rows), ""]
    else:
        out += ["No `max_payload.csv` results.", ""]
    paper_rows = [
        [name, *("×" if v is None else f"{v:.2f}" for v in vals)]
        for name, vals in paper.TABLE2_MEAN_SPEED.items()
    ]
    out += [
        "Paper (real Go2):",
        "",
        _table(["variant", *(f"{p} kg" for p in paper.TABLE2_PAYLOADS_KG)], paper_rows),
        "",
    ]
    return out


def _bounded(mean: float, std: float, above: int, below: int) -> str:
    """A mean over seeds of which ``above`` counted a lower bound and ``below`` an upper one."""
    if above and below:
        return "– (runs both above and below the grid)"
    return ("≥ " if above else "≤ " if below else "") + pm(mean, std, ".1f")


def _capacity_label(protocol: str, speed: float) -> str:
    if protocol == "max_payload":
        return CAPACITY_NAMES[protocol]
    return f"{CAPACITY_NAMES[protocol]}, carried at ≥ {speed:g} m/s"


def _fifty(r) -> str:
    """A run's 50 % failure payload from its row of capacity_runs.csv."""
    f = Fifty(r.p50_status, r.p50_kg, r.p50_lo_kg, r.p50_hi_kg, r.level, r.resamples, 0,
              (r.grid_min_kg, r.grid_max_kg))  # fmt: skip
    return fifty_text(f, "")


def _capacities(rep) -> list[str]:
    s = rep.settings
    runs, per_variant, modes = (
        rep.tables["capacity_runs"],
        rep.tables["capacity"],
        rep.tables["failure_modes"],
    )
    if runs.empty:
        return []
    resamples, level, _ = s.capacity
    out = [
        "## Payload capacity: the heaviest before a failure, and where half the trials fail",
        "",
        "Per run (`capacity_runs.csv`) and mean ± std over seeds (`capacity.csv`): the heaviest payload "
        "that it and every lighter one carried (the rule above), and the payload at which half the "
        f"trials fail, from a logistic fit of failure against payload with a {level * 100:g} % percentile "
        f"bootstrap interval ({resamples} resamples of the trials within each payload, "
        "`report.capacity`). A max_speed trial carried its payload when no joint sat at its torque "
        "limit, it did not fall and it reached the given speed (`report.carried_speeds`). "
        '"> N (no failure in the grid)": the 50 % lies above the tested payloads (N kg the heaviest); '
        '"separated": every trial carried up to a payload and failed above it, so the fit\'s '
        'slope is infinite and the interval is at least that gap; "extrapolated": the fit\'s '
        "50 % lies outside the tested payloads. The fit is over every tested payload: a few falls "
        "at light payloads flatten it, so where failures set in sharply its 50 % can lie past the "
        "first payload most trials failed. In a mean over seeds, a run above the grid counts its "
        "top (≥) and one that failed the lightest payload one grid step below it.",
        "",
    ]
    rows = []
    for r in per_variant.itertuples():
        bound = int(r.heaviest_bound_runs)
        heaviest = ("≥ " if bound else "") + pm(r.heaviest_kg_mean, r.heaviest_kg_std, ".1f")
        if bound:
            heaviest += f" ({bound} of {r.n_runs} without a failure)"
        fifty = _bounded(r.p50_kg_mean, r.p50_kg_std, r.p50_above_runs, r.p50_below_runs)
        if r.p50_undefined_runs:
            fifty += f" ({r.p50_undefined_runs} of {r.n_runs} without an estimate)"
        rows.append([r.variant, _capacity_label(r.protocol, r.carried_speed), heaviest, fifty, str(r.n_runs)])
    out += [
        _table(
            ["variant", "capacity", "heaviest before a failure (kg)", "50 % failure payload (kg)", "runs"],
            rows,
        ),
        "",
    ]
    rows = []
    for r in runs.itertuples():
        if math.isnan(r.heaviest_kg):
            heaviest = f"none (fails at {r.grid_min_kg:g})"
        else:
            heaviest = ("≥ " if r.heaviest_lower_bound else "") + f"{r.heaviest_kg:g}"
        rows.append([r.run, _capacity_label(r.protocol, r.carried_speed), heaviest, _fifty(r)])
    out += [
        f"Per run, the 50 % failure payload with its {level * 100:g} % interval:",
        "",
        _table(["run", "capacity", "heaviest before a failure (kg)", "50 % failure payload (kg)"], rows),
        "",
    ]
    out += _failure_modes(rep, runs, modes)
    return out


def _failure_modes(rep, runs: pd.DataFrame, modes: pd.DataFrame) -> list[str]:
    """Trials per failure mode, summed over each variant's runs: at the payload that ended
    each run's capacity, and over the whole grid."""
    out = [
        "Why the trials failed (`failure_modes.csv`), summed over the seeds: at the payload that ended "
        "each run's capacity (its first failed payload; none for a run without one) and over the whole "
        f"grid, at `report.moving_speed` ({rep.settings.moving_speed:g} m/s).",
        "",
    ]
    for protocol in ("max_speed", "max_payload"):
        m = modes[modes["protocol"] == protocol]
        if m.empty:
            continue
        cols = [NONE, *(c for c in MODES[protocol] if c != UNRECORDED or m[c].sum() > 0)]
        rows = []
        for (variant, where), g in m.groupby(["variant", "where"], sort=False):
            label = "first failed payload" if where == "first_failed" else "whole grid"
            rows.append([variant, label, *(f"{g[c].sum():.0f}" for c in cols)])
        out += [f"{CAPACITY_NAMES[protocol]}:", "", _table(["variant", "trials at", *cols], rows), ""]
    old = runs[~runs["torque_recorded"].astype(bool)]["run"].unique()
    if len(old):
        out += [
            f"{len(old)} run(s) were evaluated before the torque-limit rule: their CSVs do not say "
            "whether a joint sat at its limit, so no trial of theirs fails by it"
            + (", and their course failures' modes are unrecorded." if modes[UNRECORDED].sum() > 0 else "."),
            "",
        ]
    return out


def _fig6(rep) -> list[str]:
    out = [
        "## Fig 6: energy (the gate ablation)",
        "",
        "![Fig 6](fig6_energy.png)",
        "",
        f"**Paper:** {paper.FIGURE_CLAIMS['fig6']}",
        "",
        "**Here** (`energy.csv`; `power_vs_gate_off_pct` is each gated variant's power against the "
        "same variant without the gate at the same speed and payload):",
        "",
    ]
    if rep.savings:
        out += [
            f"- {sv.variant} vs {sv.baseline}: {sv.average_pct:+.1f} % power on average, "
            f"{sv.peak_pct:+.1f} % at best, over {sv.n_conditions} (speed, payload) conditions."
            for sv in rep.savings
        ]
    else:
        out.append("- no gate-on/gate-off pair with energy results.")
    if rep.test_savings:
        # The three-way split: the reward term's share (reward-only vs w/o, above) and the
        # energy test's (AHC vs reward-only, here); `power_vs_reward_only_pct` in energy.csv.
        out += [
            f"- {sv.variant} vs {sv.baseline} (the energy test alone, the same reward): "
            f"{sv.average_pct:+.1f} % power on average, {sv.peak_pct:+.1f} % at best, over "
            f"{sv.n_conditions} conditions."
            for sv in rep.test_savings
        ]
    return [*out, ""]


def _table1(rep) -> list[str]:
    t = rep.tables.get("payload_stages")
    if t is None or not len(t):
        return []
    rows = [
        [
            r.variant,
            str(r.stage),
            f"{r.runs_reached}/{r.runs}",
            pm(r.first_iteration_mean, r.first_iteration_std, ".0f"),
            f"{r.range_kg} kg",
            f"{r.table1_share:.2f}",
            pm(r.share_mean, r.share_std),
        ]
        for r in t.itertuples()
    ]
    return [
        "## Table I: the payload stages as training ran them",
        "",
        "Each stage's first iteration (`payload_stage` in metrics.csv) and the share of the envs' payloads "
        "in each range at that stage's snapshots (1 kg bins) from one episode's length after it began, when every "
        "env has redrawn its payload, beside the configured share (`payload_stages.csv`).",
        "",
        _table(
            [
                "variant",
                "stage",
                "runs reached",
                "from iteration",
                "range",
                "Table I share",
                "measured share",
            ],
            rows,
        ),
        "",
    ]


def _fig7(rep, summary) -> list[str]:
    lines = []
    for v in rep.variants:
        r = pm(_get(summary, v.name, "final_reward_mean"), _get(summary, v.name, "final_reward_std"))
        a = pm(
            _get(summary, v.name, "final_command_area_mean"), _get(summary, v.name, "final_command_area_std")
        )
        lines.append(f"- {v.name}: final mean episode return {r}, command area {a} m/s·rad/s.")
    return [
        "## Fig 7: training",
        "",
        "![Fig 7](fig7_training.png)",
        "",
        f"**Paper:** {paper.FIGURE_CLAIMS['fig7']}",
        "",
        "**Here** (`training.csv`, mean ± std over seeds per iteration; the last iteration of each run):",
        "",
        *lines,
        "",
    ]
