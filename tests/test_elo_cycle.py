"""benchmarks/elo_cycle.py: the Elo rating's cycle period, from metrics.csv."""

import pathlib

import numpy as np
import pandas as pd
from bench_helpers import load_benchmark

elo_cycle = load_benchmark("elo_cycle")


def _run(root: pathlib.Path, name: str, period: float | None) -> pathlib.Path:
    it = np.arange(1, 1301)
    rng = np.random.default_rng(0)
    rating = 1300 + 350 * np.sin(2 * np.pi * it / period) + rng.normal(0, 30, it.size) if period else np.nan
    win = 0.6 + 0.2 * np.sin(2 * np.pi * it / (period or 1)) if period else 0.5
    run = root / name
    run.mkdir()
    pd.DataFrame({"iteration": it, "policy_rating": rating, "mean_win_rate": win}).to_csv(
        run / "metrics.csv.gz", index=False
    )
    return run


def test_finds_the_period_and_skips_runs_without_ratings(tmp_path, capsys):
    elo = _run(tmp_path, "elo", 43.0)
    grid = _run(tmp_path, "grid", None)
    out = tmp_path / "cycle.png"
    assert elo_cycle.main([str(elo), str(grid), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "elo: period 43 iterations" in text
    assert "grid: no policy rating" in text
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_missing_run_is_one_error_line(tmp_path, capsys):
    assert elo_cycle.main([str(tmp_path / "nowhere")]) == 2
    assert capsys.readouterr().out.startswith("error: ")


def test_reads_the_elo_curve_of_a_curriculum_demo(tmp_path, capsys):
    it = np.arange(1, 1301)
    rows = []
    for name, period in (("elo", 61.0), ("grid", 37.0)):
        rating = 3000 + 2.0 * it + 300 * np.sin(2 * np.pi * it / period)  # climbing, as the demo's does
        rows.append(
            pd.DataFrame({"iteration": it, "curriculum": name, "policy_rating": rating, "mean_win_rate": 0.8})
        )
    demo = tmp_path / "demo"
    demo.mkdir()
    pd.concat(rows).to_csv(demo / "curves.csv", index=False)
    assert elo_cycle.main([str(demo)]) == 0
    assert "demo: period 61 iterations" in capsys.readouterr().out


def test_a_run_too_short_for_the_longest_period_is_skipped(tmp_path, capsys):
    # 150 iterations after --after: the detrended series would be shorter than the lags searched.
    short = _run(tmp_path, "short", 43.0)
    assert elo_cycle.main([str(short), "--after", "1150"]) == 0
    assert "short: fewer than 191 iterations after 1150" in capsys.readouterr().out
