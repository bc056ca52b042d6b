"""The report's tables: eval protocols and training curves aggregated over seeds (pandas).

Per run and condition first, then over a variant's seeds: `docs/design.md` §10.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from ahc.eval.capacity import heaviest_before_failure
from ahc.report.discovery import PROTOCOLS, Protocol
from ahc.report.variants import Variant, gate_twin

# Condition values (kg, m/s) are rounded before grouping: the same payload written by two runs
# may differ in its last float digits after a CSV round trip. 1e-6 is far below any grid step.
KEY_DECIMALS = 6


def cell(table: pd.DataFrame, name: str, **where: float) -> pd.DataFrame:
    """The rows of variant ``name`` in an aggregated table at one condition (``vx_cmd=3``, …)."""
    if not len(table):  # no results of the protocol: maybe not even its columns
        return table
    t = table[table["variant"] == name]
    for k, v in where.items():
        t = t[(t[k] - v).abs() < 10.0**-KEY_DECIMALS]
    return t


def _per_run(df: pd.DataFrame, proto: Protocol, min_speed: float) -> pd.DataFrame:
    df = df.copy()
    for k in proto.keys:
        df[k] = df[k].round(KEY_DECIMALS)
    df["_failed"] = proto.failed(df, min_speed).astype(float)
    ok = df["_failed"] == 0
    g = df.groupby(list(proto.keys), sort=True)
    out = pd.DataFrame(
        {
            "failure_rate": g["_failed"].mean(),
            "fall_rate": g[proto.fail].mean(),
            "n_trials": g[proto.fail].size(),
        }
    )
    for m in proto.metrics:
        out[m] = df[m].where(ok).groupby([df[k] for k in proto.keys]).mean()
    return out.reset_index()


def protocol_table(
    variants: list[Variant], name: str, failure_fraction: float, min_speed: float
) -> pd.DataFrame:
    """One eval protocol over every variant: one row per (variant, condition)."""
    proto = PROTOCOLS[name]
    per_run = [
        _per_run(run.eval[name], proto, min_speed).assign(variant=v.name)
        for v in variants
        for run in v.runs
        if name in run.eval
    ]
    cols = ["variant", *proto.keys]
    for m in proto.metrics:
        cols += [f"{m}_mean", f"{m}_std"]
    cols += [
        "failure_rate",
        *(["fell_rate"] if proto.min_speed_failure else []),
        "failed",
        "n_runs",
        "n_trials",
    ]
    if not per_run:
        return pd.DataFrame(columns=cols)
    df = pd.concat(per_run, ignore_index=True)
    g = df.groupby(["variant", *proto.keys], sort=False)
    agg = {}
    for m in proto.metrics:
        agg[f"{m}_mean"] = g[m].mean()
        agg[f"{m}_std"] = g[m].std(ddof=1)
    agg["failure_rate"] = g["failure_rate"].mean()
    agg["fell_rate"] = g["fall_rate"].mean()
    agg["n_runs"] = g["failure_rate"].size()
    agg["n_trials"] = g["n_trials"].sum()
    out = pd.DataFrame(agg).reset_index()
    out["failed"] = out["failure_rate"] > failure_fraction
    order = {v.name: i for i, v in enumerate(variants)}
    out = out.sort_values(["variant", *proto.keys], key=lambda s: s.map(order) if s.name == "variant" else s)
    return out[cols].reset_index(drop=True)


def capacity(table: pd.DataFrame) -> float:
    """The eval's capacity rule (:func:`ahc.eval.capacity.heaviest_before_failure`) on a table of
    conditions with a ``failed`` column; nan if the lightest fails."""
    cap = heaviest_before_failure(zip(table["payload_kg"], table["failed"].astype(bool), strict=True))
    return math.nan if cap is None else cap


@dataclass
class RunCapacity:
    """One run's capacity under a payload protocol (max_speed, or max_payload for Table II)."""

    kg: float  # the heaviest payload carried before the first failure; nan if the lightest fails
    lower_bound: bool  # no tested payload failed: the capacity is at least ``kg``
    floor: float  # what a failure at the lightest stands for: one grid step below it, ≥ 0


def run_capacities(
    variant: Variant, failure_fraction: float, min_speed: float, protocol: str = "max_speed"
) -> list[RunCapacity]:
    """Per evaluated run of ``variant``: its capacity under ``protocol``."""
    proto = PROTOCOLS[protocol]
    out = []
    for run in variant.runs:
        if protocol not in run.eval:
            continue
        t = _per_run(run.eval[protocol], proto, min_speed)
        t["failed"] = t["failure_rate"] > failure_fraction
        kg = np.sort(t["payload_kg"].to_numpy(dtype=float))
        step = float(kg[1] - kg[0]) if len(kg) > 1 else 0.0
        out.append(RunCapacity(capacity(t), bool(not t["failed"].any()), max(float(kg[0]) - step, 0.0)))
    return out


def add_gate_saving(
    energy: pd.DataFrame, variants: list[Variant], tracked_fraction: float = 0.0
) -> pd.DataFrame:
    """``power_vs_gate_off_pct``: a gated variant's power relative to its twin without the gate
    (AHC vs AHC w/o) at the same (v_x^cmd, payload), in %, where neither failed and both ran at
    least ``tracked_fraction`` of the commanded speed (0: no speed test): a robot that stands
    draws less power without saving any. Where a gated variant has a reward-only twin (the same
    reward, no energy test), ``power_vs_reward_only_pct`` likewise: the energy test's own share."""
    energy = _relative_power(energy, variants, "off", "power_vs_gate_off_pct", tracked_fraction)
    if any(gate_twin(v, variants, "reward_only") for v in variants):
        energy = _relative_power(
            energy, variants, "reward_only", "power_vs_reward_only_pct", tracked_fraction
        )
    return energy


def _relative_power(
    energy: pd.DataFrame, variants: list[Variant], gate: str, column: str, tracked_fraction: float
) -> pd.DataFrame:
    """``column``: each variant's power relative to its twin with gate option ``gate``, in %."""
    energy = energy.copy()
    energy[column] = np.nan
    if energy.empty:
        return energy
    keys = ["vx_cmd", "payload_kg"]
    for v in variants:
        twin = gate_twin(v, variants, gate)
        if twin is None:
            continue
        mine = energy[energy["variant"] == v.name].set_index(keys)
        other = energy[energy["variant"] == twin.name].set_index(keys)
        both = mine.index.intersection(other.index)
        ok = ~mine.loc[both, "failed"].to_numpy() & ~other.loc[both, "failed"].to_numpy()
        cmd = both.get_level_values("vx_cmd").to_numpy(dtype=float)
        for side in (mine, other) if tracked_fraction > 0 else ():
            speed = side.loc[both, "mean_speed_mean"].to_numpy(dtype=float)
            ok &= speed >= tracked_fraction * cmd
        pct = (mine.loc[both, "power_w_mean"] / other.loc[both, "power_w_mean"] - 1.0) * 100.0
        pct = pct[ok]
        idx = energy.index[energy["variant"] == v.name]
        lookup = energy.loc[idx].set_index(keys).index
        energy.loc[idx, column] = pct.reindex(lookup).to_numpy()
    return energy


@dataclass
class Paired:
    """Variant a against variant b over the conditions both ran without failing."""

    n_conditions: int
    n_a_higher: int
    mean_difference: float  # a − b, or (a / b − 1)·100 % when relative
    relative: bool


def aligned(
    table: pd.DataFrame, a: str, b: str, keys: list[str], *, where=None, drop_failed: bool = True
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Variant a's and b's rows of a protocol table at the conditions both have (``where`` a
    row mask first; without ``drop_failed``, failed conditions too), indexed by ``keys`` in the
    same order."""
    t = table if where is None else table[where]
    if drop_failed:
        t = t[~t["failed"].astype(bool)]
    mine = t[t["variant"] == a].set_index(keys)
    other = t[t["variant"] == b].set_index(keys)
    both = mine.index.intersection(other.index)
    return mine.loc[both], other.loc[both]


def paired(
    table: pd.DataFrame, a: str, b: str, column: str, keys: list[str], *, relative: bool = False, where=None
) -> Paired | None:
    """The paper's "A is faster than B at every payload", "AHC (w/o) is close to WTW": a
    protocol table's ``column`` for a and b compared at each shared condition (``where`` a row
    mask first). None when the two share no condition."""
    if table.empty:
        return None
    mine, other = aligned(table, a, b, keys, where=where)
    if not len(mine):
        return None
    x, y = mine[column].to_numpy(dtype=float), other[column].to_numpy(dtype=float)
    diff = (x / y - 1.0) * 100.0 if relative else x - y
    return Paired(len(x), int((x > y).sum()), float(diff.mean()), relative)


def at_speeds(table: pd.DataFrame, speeds) -> np.ndarray:
    """Row mask: the rows whose v_x^cmd is one of ``speeds``."""
    at = np.zeros(len(table), dtype=bool)
    for s in speeds:
        at |= np.isclose(table["vx_cmd"].to_numpy(dtype=float), s, rtol=0.0, atol=10.0**-KEY_DECIMALS)
    return at


@dataclass
class Saving:
    variant: str
    baseline: str
    average_pct: float
    peak_pct: float
    n_conditions: int


def gate_savings(energy: pd.DataFrame, variants: list[Variant], speeds, gate: str = "off") -> list[Saving]:
    """The paper's "average energy saving" of the gate: the mean of
    ``power_vs_gate_off_pct`` over the payloads at the energy speeds, and its most negative.
    ``gate="reward_only"``: the same against the reward-only twin (the energy test's share)."""
    out: list[Saving] = []
    column = "power_vs_gate_off_pct" if gate == "off" else "power_vs_reward_only_pct"
    if energy.empty or column not in energy:
        return out
    at = at_speeds(energy, speeds)
    for v in variants:
        twin = gate_twin(v, variants, gate)
        if twin is None:
            continue
        pct = energy.loc[at & (energy["variant"] == v.name), column].dropna()
        if len(pct):
            out.append(Saving(v.name, twin.name, float(pct.mean()), float(pct.min()), len(pct)))
    return out


def close_power(energy: pd.DataFrame, a: str, b: str, speeds, tracked_fraction: float) -> Paired | None:
    """a's power against b's, in %, at ``speeds`` where neither failed and both ran at least
    ``tracked_fraction`` of the command (the paper's "AHC (w/o) is close to WTW")."""
    if energy.empty:
        return None
    where = at_speeds(energy, speeds)
    where &= (energy["mean_speed_mean"] >= tracked_fraction * energy["vx_cmd"]).to_numpy()
    return paired(energy, a, b, "power_w_mean", ["vx_cmd", "payload_kg"], relative=True, where=where)


def training_table(variants: list[Variant], reward: str, area: str) -> pd.DataFrame:
    """Reward and command area per iteration, mean ± std over the runs of each variant."""
    parts = [
        run.metrics[["iteration", reward, area]]
        .rename(columns={reward: "reward", area: "command_area"})
        .assign(variant=v.name)
        for v in variants
        for run in v.runs
        if run.metrics is not None
    ]
    cols = [
        "variant",
        "iteration",
        "reward_mean",
        "reward_std",
        "command_area_mean",
        "command_area_std",
        "n_runs",
    ]
    if not parts:
        return pd.DataFrame(columns=cols)
    df = pd.concat(parts, ignore_index=True)
    g = df.groupby(["variant", "iteration"], sort=False)
    out = pd.DataFrame(
        {
            "reward_mean": g["reward"].mean(),
            "reward_std": g["reward"].std(ddof=1),
            "command_area_mean": g["command_area"].mean(),
            "command_area_std": g["command_area"].std(ddof=1),
            "n_runs": g["reward"].size(),
        }
    ).reset_index()
    order = {v.name: i for i, v in enumerate(variants)}
    out = out.sort_values(["variant", "iteration"], key=lambda s: s.map(order) if s.name == "variant" else s)
    return out[cols].reset_index(drop=True)


@dataclass
class Heatmap:
    """Fig 3 data of one variant."""

    it_edges: np.ndarray  # (windows + 1,) iteration edges of the snapshot windows
    vx_edges: np.ndarray  # (columns + 1,) v_x edges of the command grid (m/s)
    share: np.ndarray  # (windows, columns) share of the window's sampled commands per column
    empty: int  # windows (over runs) without a sampled command
    windows: int  # windows over runs
    other_grid: list[str]  # runs left out: their v_x grid differs from the first run's


def sampling_heatmap(variant: Variant) -> Heatmap | None:
    """Fig 3 data of one variant, or None without snapshots.

    Each snapshot's window is the iterations since the previous one; its histogram is the
    difference of the running totals (``vx_counts_total``), normalised to sum to 1. A window
    with no sampled command (tiny runs) shows the sampling distribution (``vx_marginal``)
    instead. Runs are averaged per window.
    """
    runs = [r for r in variant.runs if r.snapshots]
    if not runs:
        return None
    edges = runs[0].snapshots[0]["vx_edges"]
    rows: dict[int, list[np.ndarray]] = {}
    empty = total = 0
    other_grid = []
    for run in runs:
        if any(
            s["vx_edges"].shape != edges.shape or not np.allclose(s["vx_edges"], edges) for s in run.snapshots
        ):
            other_grid.append(run.name)
            continue
        prev = np.zeros_like(edges[:-1])
        for s in run.snapshots:
            counts = s["vx_counts_total"] - prev
            prev = s["vx_counts_total"]
            total += 1
            if counts.sum() > 0 and (counts >= 0).all():
                share = counts / counts.sum()
            else:
                empty += 1
                m = s["vx_marginal"]
                share = m / m.sum() if m.sum() > 0 else np.full_like(m, np.nan)
            rows.setdefault(s["iteration"], []).append(share)
    if not rows:
        return None
    iters = np.array(sorted(rows))
    share = np.stack([np.nanmean(np.stack(rows[i]), axis=0) for i in iters])
    return Heatmap(np.concatenate([[0], iters]), edges, share, empty, total, other_grid)


def stage_changes(variant: Variant) -> dict[int, float]:
    """Payload stage -> median over runs of the iteration it began at: the start of the first
    snapshot window that ends at that stage (the change happened inside that window)."""
    firsts: dict[int, list[int]] = {}
    for run in variant.runs:
        seen, prev = set(), 0
        for s in run.snapshots:
            st = s.get("payload_stage")
            if st is not None and st > 1 and st not in seen:
                seen.add(st)
                firsts.setdefault(st, []).append(prev)
            prev = s["iteration"]
    return {st: float(np.median(v)) for st, v in sorted(firsts.items())}


def episode_iterations(config) -> int:
    """Iterations one episode lasts at most (its time-out): after that many, every env has been
    reset, and so redrawn its payload, at least once. 0 where the config does not say."""
    keys = ("env.episode_length_s", "sim.dt", "sim.decimation", "algo.num_steps")
    values = [OmegaConf.select(config, k, default=None) for k in keys]
    if None in values:
        return 0
    length, dt, decimation, steps = values
    return math.ceil(round(length / (dt * decimation) / steps, 6))


def _run_payload_stages(run) -> list[dict]:
    """One row per (stage, range) of a staged-payload run: the stage's first iteration (nan if
    never reached) and the envs' share in the range over that stage's snapshots (nan if none
    has a histogram). A snapshot counts once every env has been reset since the stage began
    (one episode's length after it): before that, envs still carry the last stage's masses."""
    stages = OmegaConf.select(run.config, "payload.stages", default=None)
    if OmegaConf.select(run.config, "payload.name", default=None) != "staged" or stages is None:
        return []
    stage_col = pd.to_numeric(run.metrics.get("payload_stage", pd.Series(dtype=float)), errors="coerce")
    turnover = episode_iterations(run.config)
    rows = []
    for k, stage in enumerate(stages, start=1):
        reached = run.metrics["iteration"][stage_col >= k] if len(stage_col) else pd.Series(dtype=float)
        start = float(reached.min()) if len(reached) else math.inf
        hists = [sn["payload_kg_hist"] for sn in run.snapshots
                 if sn.get("payload_stage") == k and sn.get("payload_kg_hist") is not None
                 and (k == 1 or sn["iteration"] >= start + turnover)]  # fmt: skip
        width = max((len(h) for h in hists), default=0)
        total = np.sum([np.pad(h, (0, width - len(h))) for h in hists], axis=0) if hists else None
        kg = np.arange(width)  # each bin's lower edge
        for (lo, hi), w in zip(stage.ranges, stage.weights, strict=True):
            share = (
                total[(kg >= lo) & (kg < hi)].sum() / max(total.sum(), 1.0) if total is not None else math.nan
            )
            rows.append(
                {
                    "stage": k,
                    "range_kg": f"{float(lo):g}-{float(hi):g}",
                    "table1_share": float(w),
                    "first_iteration": start if len(reached) else math.nan,
                    "share": share,
                }
            )
    return rows


def payload_stages(variants: list[Variant]) -> pd.DataFrame:
    """Table I as training ran it: per variant, stage and payload range, the iteration each stage
    began (metrics.csv's ``payload_stage``; mean ± std over the runs that reached it) and the
    share of the envs' payloads in the range, from the snapshots taken at that stage once its
    first episodes have ended (1 kg bins),
    beside the configured share. Runs without a staged payload or histograms are left out."""
    tables = []
    for v in variants:
        per_run = [pd.DataFrame(rows) for r in v.runs if (rows := _run_payload_stages(r))]
        if not per_run:
            continue
        g = pd.concat(per_run).groupby(["stage", "range_kg", "table1_share"], sort=False)
        t = g.agg(
            runs_reached=("first_iteration", "count"),
            first_iteration_mean=("first_iteration", "mean"),
            first_iteration_std=("first_iteration", lambda x: x.std(ddof=1)),
            share_mean=("share", "mean"),
            share_std=("share", lambda x: x.std(ddof=1)),
        ).reset_index()
        t.insert(0, "variant", v.name)
        t.insert(2, "runs", len(per_run))
        tables.append(t)
    columns = ["variant", "stage", "runs", "runs_reached", "first_iteration_mean", "first_iteration_std",
               "range_kg", "table1_share", "share_mean", "share_std"]  # fmt: skip
    return pd.concat(tables)[columns].reset_index(drop=True) if tables else pd.DataFrame(columns=columns)


def sampling_summary(heatmap: Heatmap) -> dict[str, float | int]:
    """The last window of a Fig 3 heatmap in two numbers: its mean sampled v_x and its
    evenness, the normalised entropy over the v_x columns the variant ever sampled (1 = uniform
    over them, as WTW's distribution becomes; low = concentrated, as AHC's frontier focus)."""
    vx_edges, share = heatmap.vx_edges, heatmap.share
    centres = 0.5 * (vx_edges[1:] + vx_edges[:-1])
    last = share[-1]
    ever = np.nansum(share, axis=0) > 0
    p = np.where(np.isfinite(last), last, 0.0)[ever]
    mean_vx = float((centres[ever] * p).sum() / p.sum()) if p.sum() > 0 else math.nan
    if ever.sum() > 1 and p.sum() > 0:
        q = p[p > 0] / p.sum()
        evenness = float(-(q * np.log(q)).sum() / math.log(ever.sum()))
    else:
        evenness = math.nan
    return {"mean_vx": mean_vx, "evenness": evenness, "empty": heatmap.empty, "windows": heatmap.windows}
