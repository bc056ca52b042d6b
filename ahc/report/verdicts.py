"""A verdict on each of the paper's claims, by the rules docs/reproduction.md fixed before the
study's first run (its section "How a verdict is decided"; in short, `docs/design.md` §10).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from ahc.eval.capacity import heaviest_before_failure
from ahc.report import aggregate, paper

REPRODUCED, PARTLY, NOT = "reproduced", "partly", "not reproduced"
ONE_SEED, NOT_RUN, UNDECIDED = "one seed", "not run", "undecided"
# The rules' own thresholds (docs/reproduction.md): a capacity lead of at least half the
# paper's 21 vs 17 kg; "close" power within half the gate's claimed saving; the tracking cells
# that are "high speed and payload".
MIN_CAPACITY_LEAD_KG = 2.0
CLOSE_POWER_PCT = 10.0
HIGH_SPEED = 2.0
HIGH_PAYLOAD_KG = 12.0


@dataclass(frozen=True)
class Claim:
    claim: str
    paper: str
    ours: str
    seeds: str  # runs per variant that the numbers come from, "a vs b"
    verdict: str


def beats(d: float, spread: float, min_lead: float = 0.0) -> str:
    """ "A beats B" on ``d``, the mean difference turned so that the paper's direction is > 0."""
    if not d > 0:
        return NOT
    return REPRODUCED if d > spread and d >= min_lead else PARTLY


def at_every(d: np.ndarray, spread: np.ndarray) -> str:
    """ "A beats B at every condition" over the conditions both ran (``d`` as in :func:`beats`)."""
    if (d > spread).all():
        return REPRODUCED
    return PARTLY if (d > 0).sum() > len(d) / 2 else NOT


def _both(a: int, b: int, verdict: str) -> str:
    return verdict if min(a, b) >= 2 else ONE_SEED


def _sd(x: pd.Series) -> float:
    return float(x.std(ddof=1)) if len(x) > 1 else math.nan


def _capacity(rep, names, protocol: str, claim: str, theirs: str, min_lead: float) -> Claim:
    s = rep.settings
    a, b = names.get(paper.AHC), names.get(paper.WTW)
    caps = [
        aggregate.run_capacities(v, s.failure_fraction, s.moving_speed, protocol) if v else [] for v in (a, b)
    ]
    if not caps[0] or not caps[1]:
        return Claim(claim, theirs, "–", f"{len(caps[0])} vs {len(caps[1])}", NOT_RUN)
    # A run that fails the lightest payload counts as one grid step below it (docs/reproduction.md).
    kg = [pd.Series([c.floor if math.isnan(c.kg) else c.kg for c in cs]) for cs in caps]
    bound = [any(c.lower_bound for c in cs) for cs in caps]
    d, spread = kg[0].mean() - kg[1].mean(), np.nansum([_sd(kg[0]), _sd(kg[1])])
    ours = " vs ".join(
        f"{'≥ ' if bd else ''}{k.mean():.1f} ± {_sd(k):.1f} kg".replace(" ± nan", "")
        for k, bd in zip(kg, bound, strict=True)
    )
    if all(all(c.lower_bound for c in cs) for cs in caps):
        verdict = UNDECIDED  # both carried every tested payload
    else:
        verdict = beats(d, spread, min_lead)
    return Claim(claim, theirs, ours, f"{len(kg[0])} vs {len(kg[1])}", _both(len(kg[0]), len(kg[1]), verdict))


def _max_speed(rep) -> Claim:
    claim, theirs = "AHC faster than WTW at every payload (Fig 5 top)", "yes"
    t = rep.tables["max_speed_vs_payload"]
    if t.empty or not {paper.AHC, paper.WTW} <= set(t["variant"]):
        return Claim(claim, theirs, "–", "–", NOT_RUN)
    a, b = aggregate.aligned(t, paper.AHC, paper.WTW, ["payload_kg"])
    if not len(a):
        return Claim(claim, theirs, "– (no payload that both carried)", "–", NOT_RUN)
    d = (a["max_speed_mean"] - b["max_speed_mean"]).to_numpy()
    spread = np.nan_to_num(a["max_speed_std"].to_numpy()) + np.nan_to_num(b["max_speed_std"].to_numpy())
    ours = (
        f"AHC ahead at {(d > 0).sum()} of {len(d)} payloads both carried (beyond the spread at "
        f"{(d > spread).sum()}), by {d.mean():+.2f} m/s on average"
    )
    return Claim(
        claim, theirs, ours, _seeds(a, b), _both(a["n_runs"].min(), b["n_runs"].min(), at_every(d, spread))
    )


def _seeds(a: pd.DataFrame, b: pd.DataFrame) -> str:
    return f"{a['n_runs'].min()} vs {b['n_runs'].min()}"


def _tracking(rep) -> Claim:
    claim = "tracking error at high speed and payload: AHC low, WTW rises sharply (Fig 5 bottom)"
    theirs = "yes"
    t = rep.tables["tracking_rmse"]
    if t.empty or not {paper.AHC, paper.WTW} <= set(t["variant"]):
        return Claim(claim, theirs, "–", "–", NOT_RUN)
    high = (t["vx_cmd"] >= HIGH_SPEED - 1e-6) & (t["payload_kg"] >= HIGH_PAYLOAD_KG - 1e-6)
    a, b = aggregate.aligned(t, paper.AHC, paper.WTW, ["vx_cmd", "payload_kg"], where=high, drop_failed=False)
    fa, fb = a["failed"].astype(bool).to_numpy(), b["failed"].astype(bool).to_numpy()
    # A cell that one policy fails and the other tracks counts for the one that tracks.
    lower = (~fa & (fb | (a["rmse_mean"].to_numpy() < b["rmse_mean"].to_numpy())))[~(fa & fb)]
    high = f"v_x ≥ {HIGH_SPEED:g} m/s, ≥ {HIGH_PAYLOAD_KG:g} kg"
    if not len(lower):
        return Claim(claim, theirs, f"– (no cell of {high} that both ran and either tracked)", "–", NOT_RUN)
    cond = (paper.REAL_ROBOT_VX_CMD, paper.REAL_ROBOT_PAYLOAD_KG)
    at = ""
    if cond in a.index:
        ra, rb = (x.loc[cond] for x in (a, b))
        at = "; at {:g} m/s, {:g} kg: {} vs {}".format(
            *cond, *("×" if r["failed"] else f"{r['rmse_mean']:.2f}" for r in (ra, rb))
        )
    ours = f"AHC's RMSE lower at {lower.sum()} of {len(lower)} cells of {high}{at}"
    verdict = REPRODUCED if lower.all() else PARTLY if lower.sum() > len(lower) / 2 else NOT
    return Claim(claim, theirs, ours, _seeds(a, b), _both(a["n_runs"].min(), b["n_runs"].min(), verdict))


def _savings(rep, names) -> list[Claim]:
    sv = next((x for x in rep.savings if x.variant == paper.AHC and x.baseline == paper.AHC_WO), None)
    out = []
    for claim, theirs, pct in (
        ("average power, AHC vs AHC w/o (Fig 6)", paper.POWER_SAVING_AVG_PCT, sv and sv.average_pct),
        ("peak power saving, AHC vs AHC w/o (Fig 6)", paper.POWER_SAVING_PEAK_PCT, sv and sv.peak_pct),
    ):
        if sv is None or pct is None:
            out.append(Claim(claim, f"{theirs:+.2f} %", "–", "–", NOT_RUN))
            continue
        verdict = REPRODUCED if pct <= theirs / 2 else PARTLY if pct < 0 else NOT
        n = (names[paper.AHC].evaluated, names[paper.AHC_WO].evaluated)
        ours = f"{pct:+.1f} % over {sv.n_conditions} conditions"
        out.append(Claim(claim, f"{theirs:+.2f} %", ours, f"{n[0]} vs {n[1]}", _both(*n, verdict)))
    return out


def _close_power(rep, names) -> Claim:
    claim, theirs = "AHC w/o ≈ WTW in power (Fig 6)", "close"
    close = rep.close_power
    if close is None:
        return Claim(claim, theirs, "–", "–", NOT_RUN)
    verdict = REPRODUCED if abs(close.mean_difference) < CLOSE_POWER_PCT else NOT
    n = (names[paper.AHC_WO].evaluated, names[paper.WTW].evaluated)
    ours = f"{close.mean_difference:+.1f} % over {close.n_conditions} conditions"
    return Claim(claim, theirs, ours, f"{n[0]} vs {n[1]}", _both(*n, verdict))


def _area(rep, names) -> Claim:
    claim, theirs = "command area grows faster and larger under AHC (Fig 7)", "yes"
    t = rep.tables["training"]
    if t.empty or not {paper.AHC, paper.WTW} <= set(t["variant"]):
        return Claim(claim, theirs, "–", "–", NOT_RUN)
    a, b = (t[t["variant"] == n].set_index("iteration") for n in (paper.AHC, paper.WTW))
    last = int(min(a.index.max(), b.index.max()))
    points = []
    for it in (last // 2, last):
        ra, rb = a.loc[a.index[a.index <= it].max()], b.loc[b.index[b.index <= it].max()]
        d = ra["command_area_mean"] - rb["command_area_mean"]
        spread = np.nansum([ra["command_area_std"], rb["command_area_std"]])
        points.append((it, ra["command_area_mean"], rb["command_area_mean"], beats(d, spread)))
    ours = "; ".join(f"iteration {it}: {x:.1f} vs {y:.1f}" for it, x, y, _ in points)
    verdicts = {v for *_, v in points}
    verdict = verdicts.pop() if len(verdicts) == 1 else PARTLY
    n = (int(a["n_runs"].min()), int(b["n_runs"].min()))
    return Claim(claim, theirs, ours, f"{n[0]} vs {n[1]}", _both(*n, verdict))


def claims(rep) -> list[Claim]:
    """Every claim of docs/reproduction.md's table, in its order."""
    names = {v.name: v for v in rep.variants}
    sim = f"{paper.SIM_MAX_PAYLOAD_KG[paper.AHC]:g} kg vs {paper.SIM_MAX_PAYLOAD_KG[paper.WTW]:g} kg"
    return [
        _capacity(
            rep,
            names,
            "max_speed",
            "max payload in simulation, AHC vs WTW (Fig 5 top)",
            sim,
            MIN_CAPACITY_LEAD_KG,
        ),
        _max_speed(rep),
        _tracking(rep),
        *_savings(rep, names),
        _close_power(rep, names),
        _area(rep, names),
        _capacity(
            rep,
            names,
            "max_payload",
            "payload capacity at 1 m/s, AHC vs WTW (Table II, real robot)",
            _table2_theirs(),
            0.0,
        ),
    ]


def paper_table2_capacity(name: str) -> float:
    """The paper's Table II capacity of ``name`` by the eval's rule: the heaviest before the first ×."""
    failed = [v is None for v in paper.TABLE2_MEAN_SPEED[name]]
    kg = heaviest_before_failure(zip(paper.TABLE2_PAYLOADS_KG, failed, strict=True))
    assert kg is not None  # both robots carried the table's lightest payload
    return kg


def _table2_theirs() -> str:
    return " vs ".join(f"{paper_table2_capacity(n):g} kg" for n in (paper.AHC, paper.WTW))


def table(rep) -> pd.DataFrame:
    return pd.DataFrame([asdict(c) for c in claims(rep)], columns=list(Claim.__dataclass_fields__))
