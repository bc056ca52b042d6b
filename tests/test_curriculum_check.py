"""python -m ahc.eval.curriculum_check: the Elo rating's cycle and the gate's share of a run."""

import json

import numpy as np
import pandas as pd
import pytest
import torch
from cli_helpers import TINY, only_run, run_ahc
from omegaconf import OmegaConf

from ahc.config import compose
from ahc.curriculum.gate import SegmentLog
from ahc.eval import curriculum_check


def _run_folder(root, rating, *, gate="on"):
    """A run folder as training leaves it: metrics.csv, .hydra/config.yaml and segments.pt whose
    tracked segments at |v_x| 0.25 are rejected one in four, those at 1.25 m/s one in ten."""
    run = root / "run"
    (run / ".hydra").mkdir(parents=True)
    OmegaConf.save(compose([f"gate={gate}"]), run / ".hydra" / "config.yaml")
    it = np.arange(1, len(rating) + 1)
    pd.DataFrame({"iteration": it, "policy_rating": rating, "mean_win_rate": 0.6}).to_csv(
        run / "metrics.csv", index=False
    )
    n = 200
    vx = torch.where(torch.arange(n) < 100, 0.25, 1.25)
    won = torch.ones(n)
    won[:100:4] = 0.0
    won[100::10] = 0.0
    ones = torch.ones(n)
    log = {
        "power": 100 * ones, "abs_vx": vx, "abs_wz": 0 * ones, "total_mass": 20 * ones, "cmd_vx": vx,
        "cmd_wz": 0 * ones, "r_vx": 0.9 * ones, "r_wz": 0.9 * ones, "r_en": 0.7 * ones, "won": won,
        "fell": 0 * ones, "steps": 500 * ones,
    }  # fmt: skip
    log["r_vx"][-20:] = 0.5  # untracked, and lost: not the gate's
    log["won"][-20:] = 0.0
    torch.save({**log, "recorded": n}, run / "segments.pt")
    return run


def test_finds_a_57_iteration_cycle_and_the_rejected_share_per_band(tmp_path, capsys):
    it = np.arange(1300)
    rng = np.random.default_rng(0)
    rating = 1000 + 2 * it + 400 * np.sin(2 * np.pi * it / 57) + rng.normal(0, 30, it.size)
    run = _run_folder(tmp_path, rating)
    assert curriculum_check.main([str(run)]) == 0
    text = capsys.readouterr().out
    assert "strongest period 57 iterations" in text and ": a cycle" in text
    out = run / "eval" / "curriculum_check"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["elo"]["cycle"] is True and 55 <= summary["elo"]["lag"] <= 59
    assert summary["elo"]["share_50_65"] > 0.5
    bands = pd.read_csv(out / "gate_bands.csv").set_index("band")
    assert bands.loc["0-0.5", "tracked"] == 100 and bands.loc["0-0.5", "rejected_share"] == pytest.approx(
        0.25
    )
    assert bands.loc["1-1.5", "tracked"] == 80 and bands.loc["1-1.5", "rejected_share"] == pytest.approx(0.1)
    assert bands.loc["all", "tracked"] == 180
    assert (out / "elo_spectrum.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(pd.read_csv(out / "elo_spectrum.csv")) > 10


def test_a_steady_rating_is_no_cycle(tmp_path, capsys):
    rng = np.random.default_rng(1)
    rating = 1500 + np.cumsum(rng.normal(0, 3, 1300))  # a slow random walk, swing ~10 points
    run = _run_folder(tmp_path, rating)
    assert curriculum_check.main([str(run), "--out", str(tmp_path / "out")]) == 0
    assert ": no cycle" in capsys.readouterr().out
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["elo"]["cycle"] is False


def test_a_trained_run_folder_and_a_missing_one(tmp_path, capsys):
    # A real (tiny) run: too short for the rating's spectrum, its segment log read per band.
    run_ahc("train", *TINY, "env.history=2", "train.iterations=2", "env.resample_s=0.1", "run_root=runs",
            cwd=tmp_path)  # fmt: skip
    run = only_run(tmp_path / "runs")
    assert curriculum_check.main([str(run)]) == 0
    text = capsys.readouterr().out
    assert "fewer than 191 rated iterations" in text and "gate: share of the logged tracked" in text
    bands = pd.read_csv(run / "eval" / "curriculum_check" / "gate_bands.csv")
    seg = SegmentLog.as_means(torch.load(run / "segments.pt", weights_only=True))[0]
    assert bands["band"].iloc[-1] == "all" and len(bands) == 8 and seg.shape[0] > 0
    assert curriculum_check.main([str(tmp_path / "nowhere")]) == 2
    assert capsys.readouterr().out.startswith("error: ")
