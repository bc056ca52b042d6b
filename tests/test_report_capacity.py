"""`ahc report`'s capacities (ahc.report.capacity): per run and per variant, the heaviest payload
before a failure and the 50 % failure payload, the failure modes, on synthetic runs written by
today's `ahc eval` and by the first study's (no torque-limit or failure-mode columns)."""

import math

import numpy as np
import pandas as pd
import pytest
from test_report import metrics, write_run

from ahc.config import compose
from ahc.eval import capacity
from ahc.eval.runner import _capacities
from ahc.report import build_report
from ahc.report.settings import ReportSettings

K = 10  # trials per payload


def trials(plan, columns):
    """plan: {payload: [mode per trial]} -> CSV rows as `ahc eval` writes them, each with
    ``columns(mode)``."""
    return [
        {"payload_kg": p, "trial": t, **columns(m), "torque_limited": int(m == "torque_limit"), "failure": m}
        for p, modes in plan.items()
        for t, m in enumerate(modes)
    ]


def speed_trials(plan):
    """max_speed.csv rows: a slow trial tops out at 0.1 m/s, the others at 1.5 m/s."""
    return trials(
        plan,
        lambda m: {
            "max_speed": 0.1 if m == "slow" else 1.5,
            "fell": int(m == "fall"),
            "torque_frac": 0.9 if m == "torque_limit" else 0.1,
        },
    )


def course_trials(plan):
    """max_payload.csv rows: a failed trial covers 2 m of the course, the others 9 m."""
    return trials(
        plan,
        lambda m: {
            "mean_speed": 0.9 if m == "none" else 0.2,
            "failed": int(m != "none"),
            "progress_m": 9.0 if m == "none" else 2.0,
            "lateral_m": 0.3,
            "torque_frac": 0.1,
        },
    )


# AHC seed 0, today's CSVs: carried at 0-1 kg, 3 of 10 held at their torque limits at 2 kg (a
# failure rate under report.failure_fraction), 8 of 10 falls at 3 kg, standing at 4 kg.
NEW_SPEED = {
    0: ["none"] * K,
    1: ["none"] * K,
    2: ["torque_limit"] * 3 + ["none"] * 7,
    3: ["fall"] * 8 + ["none"] * 2,
    4: ["slow"] * K,
}
NEW_COURSE = {13: ["none"] * K, 14: ["lateral_drift"] * 6 + ["none"] * 4, 15: ["no_progress"] * K}


def old_speed(payloads, failing=()):
    """The first study's max_speed.csv: no torque or failure columns."""
    return [
        {"payload_kg": p, "trial": t, "max_speed": 0.0 if p in failing else 1.5, "fell": int(p in failing)}
        for p in payloads
        for t in range(K)
    ]


def old_course(payloads, failing=()):
    return [
        {"payload_kg": p, "trial": t, "mean_speed": 0.9, "failed": int(p in failing)}
        for p in payloads
        for t in range(K)
    ]


def tracking_energy():
    cells = [(1.0, 0)]
    return {
        "tracking.csv": [
            {"vx_cmd": v, "payload_kg": p, "trial": 0, "rmse": 0.1, "fell": 0} for v, p in cells
        ],
        "energy.csv": [
            {
                "vx_cmd": v,
                "payload_kg": p,
                "trial": 0,
                "power_w": 100.0,
                "cot": 1.0,
                "mean_speed": 0.9,
                "fell": 0,
            }
            for v, p in cells
        ],
    }


@pytest.fixture(scope="module")
def defaults():
    return compose([], check=False)


@pytest.fixture(scope="module")
def report(tmp_path_factory, defaults):
    root = tmp_path_factory.mktemp("capacity")
    m = metrics([1.0, 2.0, 3.0], [4.0, 4.0, 4.0])
    evals = {
        "ahc_s0": {"max_speed.csv": speed_trials(NEW_SPEED), "max_payload.csv": course_trials(NEW_COURSE)},
        # Never failed: its capacities are bounds.
        "ahc_s1": {"max_speed.csv": old_speed(range(5)), "max_payload.csv": old_course([13, 14, 15], [15])},
        # Fails even the lightest payload.
        "wtw_s0": {
            "max_speed.csv": old_speed(range(5), range(5)),
            "max_payload.csv": old_course([13, 14, 15]),
        },
    }
    for name, ev in evals.items():
        seed = int(name[-1])
        wtw = name.startswith("wtw")
        over = ["curriculum=grid", "gate=off", "payload=fixed"] if wtw else []
        curriculum = "grid" if wtw else "elo"
        write_run(
            root, name, over, seed=seed, curriculum=curriculum, metrics=m, eval={**ev, **tracking_energy()}
        )
    settings = ReportSettings.from_config(defaults)
    return build_report(root, settings, defaults=defaults), evals, settings


def rows_of(rep, name):
    return pd.read_csv(rep.out / f"{name}.csv")


def test_each_runs_capacities_are_what_ahc_eval_writes_into_eval_json(report, defaults):
    rep, evals, settings = report
    runs = rows_of(rep, "capacity_runs").set_index(["run", "protocol", "carried_speed"]).sort_index()
    cfg = compose(["report.capacity.resamples=300"], check=False)
    assert settings.capacity[0] == defaults.report.capacity.resamples
    # The report's per-run figures and eval.json's are one computation: same data, same result.
    rows = evals["ahc_s0"]["max_speed.csv"]
    info = _capacities("max_speed", rows, defaults)
    r = runs.loc[("ahc_s0", "max_speed", 0.2)]
    assert info["kg"] == r.heaviest_kg == 2.0 and info["first_failed_kg"] == r.first_failed_kg == 3.0
    assert info["fifty"]["kg"] == pytest.approx(r.p50_kg) and info["fifty"]["lo"] == pytest.approx(
        r.p50_lo_kg
    )
    assert 2.0 < r.p50_kg < 3.5 and r.p50_status == "fit" and r.torque_recorded
    # Carried at 2 m/s: every max_speed of 1.5 m/s is too slow, from the lightest payload on.
    fast = runs.loc[("ahc_s0", "max_speed", 2.0)]
    assert math.isnan(fast.heaviest_kg) and fast.floor_kg == 0.0 and fast.p50_status == "below"
    assert _capacities("max_speed", rows, cfg)["by_carried_speed"]["2"]["fifty"]["status"] == "below"
    # The course: 6 of 10 drift at 14 kg, so the capacity is 13 kg.
    c = runs.loc[("ahc_s0", "max_payload")].iloc[0]
    assert (c.heaviest_kg, c.first_failed_kg) == (13.0, 14.0)
    assert 13.0 < c.p50_kg < 14.5
    # Old CSVs: their falls and `failed` still give both capacities; no torque rule.
    old = runs.loc[("ahc_s1", "max_speed", 0.2)]
    assert old.heaviest_kg == 4.0 and old.heaviest_lower_bound and old.p50_status == "above"
    assert not old.torque_recorded and old.p50_lo_kg == 4.0 and old.p50_hi_kg == math.inf
    assert runs.loc[("wtw_s0", "max_speed", 0.2)].p50_status == "below"
    sep = runs.loc[("ahc_s1", "max_payload")].iloc[0]
    assert (sep.p50_status, sep.p50_kg, sep.p50_lo_kg, sep.p50_hi_kg) == ("separated", 14.5, 14.0, 15.0)


def test_a_torque_limited_trial_is_a_failed_trial_in_the_tables(report):
    rep, _, settings = report
    t = rows_of(rep, "max_speed_vs_payload").set_index(["variant", "payload_kg"])
    # AHC at 2 kg: seed 0 failed 3 of 10 (torque limit), seed 1 none; 1.5 m/s over the others.
    assert t.loc[("AHC", 2.0), "failure_rate"] == pytest.approx((0.3 + 0.0) / 2)
    assert t.loc[("AHC", 2.0), "fell_rate"] == 0.0
    assert t.loc[("AHC", 4.0), "failure_rate"] == pytest.approx(0.5)  # slow in seed 0 only


def test_over_seeds_bounds_are_counted_and_written(report):
    rep, _, _ = report
    v = rows_of(rep, "capacity").set_index(["variant", "protocol", "carried_speed"])
    ahc = v.loc[("AHC", "max_speed", 0.2)]
    # Seed 0 carried to 2 kg, seed 1 never failed (4 kg, a bound).
    assert (ahc.heaviest_kg_mean, ahc.heaviest_kg_std) == pytest.approx((3.0, math.sqrt(2.0)))
    assert ahc.heaviest_bound_runs == 1 and ahc.p50_above_runs == 1 and ahc.n_runs == 2
    runs = rows_of(rep, "capacity_runs").set_index(["run", "protocol", "carried_speed"]).sort_index()
    assert ahc.p50_kg_mean == pytest.approx((runs.loc[("ahc_s0", "max_speed", 0.2)].p50_kg + 4.0) / 2)
    wtw = v.loc[("WTW", "max_speed", 0.2)]
    assert wtw.heaviest_kg_mean == 0.0 and wtw.p50_below_runs == 1  # a failure at 0 kg counts as 0
    md = (rep.out / "report.md").read_text()
    assert "## Payload capacity: the heaviest before a failure, and where half the trials fail" in md
    assert (
        "| AHC | max payload (Fig 5), carried at ≥ 0.2 m/s | ≥ 3.0 ± 1.4 (1 of 2 without a failure) | ≥ "
        in md
    )
    assert "| ahc_s1 | max payload (Fig 5), carried at ≥ 0.2 m/s | ≥ 4 | > 4 (no failure in the grid) |" in md
    assert (
        "| wtw_s0 | max payload (Fig 5), carried at ≥ 0.2 m/s | none (fails at 0) | < 0 (every trial failed) |"
        in md
    )
    assert "| ahc_s1 | payload capacity at 1 m/s (Table II) | 14 | 14.5 [14.0, 15.0] (separated) |" in md


def test_failure_modes_per_run_and_summed_per_variant(report):
    rep, _, _ = report
    m = rows_of(rep, "failure_modes").set_index(["run", "protocol", "where"]).sort_index()
    assert m.loc[
        ("ahc_s0", "max_speed", "first_failed"), ["none", "torque_limit", "fall", "slow"]
    ].tolist() == [
        2,
        0,
        8,
        0,
    ]
    assert m.loc[("ahc_s0", "max_speed", "grid"), ["none", "torque_limit", "fall", "slow"]].tolist() == [
        29,
        3,
        8,
        10,
    ]
    course = m.loc[("ahc_s0", "max_payload", "grid")]
    assert (course.lateral_drift, course.no_progress, course["none"]) == (6, 10, 14)
    # The first study's course CSV: failures without their mode.
    assert m.loc[("ahc_s1", "max_payload", "grid"), "unrecorded"] == K
    md = (rep.out / "report.md").read_text()
    assert "| AHC | first failed payload | 2 | 0 | 8 | 0 |" in md
    assert "2 run(s) were evaluated before the torque-limit rule" in md
    assert "their course failures' modes are unrecorded." in md


def test_the_bootstrap_uses_the_configured_resamples_and_level(report, tmp_path, defaults):
    rep, _, settings = report
    import dataclasses
    import shutil

    root = tmp_path / "again"
    shutil.copytree(rep.root, root, ignore=shutil.ignore_patterns("report"))
    s = dataclasses.replace(settings, capacity=(200, 0.5, 3))
    again = build_report(root, s, defaults=defaults)
    runs = rows_of(again, "capacity_runs").set_index(["run", "protocol", "carried_speed"]).sort_index()
    r = runs.loc[("ahc_s0", "max_speed", 0.2)]
    data = pd.DataFrame(speed_trials(NEW_SPEED))
    f = capacity.fifty(data.payload_kg, data.failure != "none", resamples=200, level=0.5, seed=3)
    assert (r.resamples, r.level) == (200, 0.5)
    assert (r.p50_lo_kg, r.p50_hi_kg) == pytest.approx((f.lo, f.hi))
    wide = (
        rows_of(rep, "capacity_runs").set_index(["run", "protocol", "carried_speed"]).sort_index().loc[r.name]
    )
    assert wide.p50_hi_kg - wide.p50_lo_kg > r.p50_hi_kg - r.p50_lo_kg  # 95 % is wider than 50 %
    assert np.isfinite(r.p50_kg)
