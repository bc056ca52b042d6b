"""The claims' verdicts by docs/reproduction.md's rules, on hand-worked runs and tables."""

import types

import numpy as np
import pandas as pd
import pytest
from test_report import make_study

from ahc.config import compose
from ahc.report import build_report, verdicts
from ahc.report.settings import ReportSettings
from ahc.report.verdicts import NOT, NOT_RUN, ONE_SEED, PARTLY, REPRODUCED


@pytest.fixture(scope="module")
def defaults():
    return compose([], check=False)


def _report(root, defaults):
    return build_report(root, ReportSettings.from_config(defaults), defaults=defaults)


def test_a_beats_b_needs_the_lead_beyond_the_spread():
    assert verdicts.beats(1.0, 0.5) == REPRODUCED
    assert verdicts.beats(0.4, 0.5) == PARTLY, "ahead, but within the seeds' spread"
    assert verdicts.beats(1.5, 0.5, min_lead=2.0) == PARTLY, "max payload also needs a 2 kg lead"
    assert verdicts.beats(0.0, 0.0) == NOT and verdicts.beats(-1.0, 0.1) == NOT
    assert verdicts.beats(float("nan"), 0.0) == NOT
    every = verdicts.at_every
    assert every(np.array([1.0, 2.0]), np.array([0.5, 0.5])) == REPRODUCED
    assert every(np.array([1.0, 0.2]), np.array([0.5, 0.5])) == PARTLY, "ahead everywhere, once within"
    assert every(np.array([1.0, 1.0, -1.0]), np.zeros(3)) == PARTLY, "ahead at more than half"
    assert every(np.array([1.0, -1.0]), np.zeros(2)) == NOT, "half is not more than half"


def test_verdicts_of_the_hand_worked_study(tmp_path, defaults):
    make_study(tmp_path)
    rep = _report(tmp_path, defaults)
    got = {c.claim.split(" (")[0]: c for c in verdicts.claims(rep)}
    # Capacities per run: AHC 10 and ≥ 20 kg, WTW 0 and 0 kg: a 15 kg lead over a 7.1 kg spread.
    cap = got["max payload in simulation, AHC vs WTW"]
    assert (cap.ours, cap.seeds, cap.verdict) == ("≥ 15.0 ± 7.1 kg vs 0.0 ± 0.0 kg", "2 vs 2", REPRODUCED)
    # Both carried only 0 kg: 2.3 vs 1.3 m/s, spread 2·sqrt(0.08) = 0.57.
    assert got["AHC faster than WTW at every payload"].verdict == REPRODUCED
    assert got["tracking error at high speed and payload: AHC low, WTW rises sharply"].verdict == NOT_RUN, (
        "WTW ran no cell of v_x ≥ 2 m/s and ≥ 12 kg"
    )
    assert got["average power, AHC vs AHC w/o"].verdict == REPRODUCED  # -27.3 % ≤ -20.5 / 2
    assert got["peak power saving, AHC vs AHC w/o"].verdict == REPRODUCED  # -49.0 % ≤ -41.16 / 2
    close = got["AHC w/o ≈ WTW in power"]
    assert (close.ours, close.verdict) == ("+0.0 % over 4 conditions", REPRODUCED)
    # Area 4 vs 4 at iteration 1 (not ahead), 7 vs 4 at 3 (beyond sqrt(2)): partly.
    area = got["command area grows faster and larger under AHC"]
    assert area.ours == "iteration 1: 4.0 vs 4.0; iteration 3: 7.0 vs 4.0" and area.verdict == PARTLY
    # Table II per run: AHC ≥ 15, ≥ 15; WTW 14 (one of two trials failed at 14 kg), 13.
    t2 = got["payload capacity at 1 m/s, AHC vs WTW"]
    assert (t2.paper, t2.ours, t2.verdict) == (
        "19 kg vs 17 kg",
        "≥ 15.0 ± 0.0 kg vs 13.5 ± 0.7 kg",
        REPRODUCED,
    )
    written = pd.read_csv(rep.out / "claims.csv")
    assert written["verdict"].tolist() == [c.verdict for c in verdicts.claims(rep)]
    assert "## The paper's claims, with verdicts" in (rep.out / "report.md").read_text()


def test_one_seed_gives_numbers_but_no_verdict(tmp_path, defaults):
    make_study(tmp_path)
    for run in ("ahc_s1", "nested/wo_s1", "wtw_s1"):
        for f in sorted((tmp_path / run).rglob("*"), reverse=True):
            f.unlink() if f.is_file() else f.rmdir()
        (tmp_path / run).rmdir()
    rep = _report(tmp_path, defaults)
    claims = verdicts.claims(rep)
    assert {c.verdict for c in claims} <= {ONE_SEED, NOT_RUN}
    cap = claims[0]
    assert (cap.ours, cap.seeds, cap.verdict) == ("10.0 kg vs 0.0 kg", "1 vs 1", ONE_SEED)


def _tracking_rep(ahc, wtw, n_runs=3):
    """A report with only a tracking table: {(vx, kg): rmse or None (failed)} per variant."""
    rows = [
        {
            "variant": name,
            "vx_cmd": vx,
            "payload_kg": kg,
            "rmse_mean": np.nan if r is None else r,
            "failed": r is None,
            "n_runs": n_runs,
        }
        for name, cells in (("AHC", ahc), ("WTW", wtw))
        for (vx, kg), r in cells.items()
    ]
    return types.SimpleNamespace(tables={"tracking_rmse": pd.DataFrame(rows)})


def test_tracking_counts_only_high_speed_and_payload_cells_and_failures_for_the_tracker():
    low = {(1.0, 0.0): 0.1, (2.0, 8.0): 0.1}  # below the 2 m/s / 12 kg corner: never counted
    ahc = {**low, (2.0, 12.0): 0.2, (3.0, 12.0): 0.3, (3.0, 16.0): None}
    wtw = {**{k: 0.05 for k in low}, (2.0, 12.0): 0.4, (3.0, 12.0): None, (3.0, 16.0): None}
    c = verdicts._tracking(_tracking_rep(ahc, wtw))
    assert c.verdict == REPRODUCED, "lower at (2, 12); WTW failed (3, 12); both failed (3, 16)"
    assert c.ours.startswith("AHC's RMSE lower at 2 of 2 cells") and c.ours.endswith(
        "at 3 m/s, 12 kg: 0.30 vs ×"
    )
    wtw[(3.0, 12.0)] = 0.1
    assert verdicts._tracking(_tracking_rep(ahc, wtw)).verdict == NOT, "lower at one cell of two"
    wtw[(3.0, 16.0)] = 0.5
    assert verdicts._tracking(_tracking_rep(ahc, wtw)).verdict == NOT, "AHC failed where WTW tracked"
    ahc[(3.0, 16.0)] = 0.4
    assert verdicts._tracking(_tracking_rep(ahc, wtw)).verdict == PARTLY, "lower at two cells of three"
