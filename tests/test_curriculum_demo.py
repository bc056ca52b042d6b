"""`ahc curriculum-demo`: the Elo curriculum wastes fewer samples and grows the area as fast."""

import csv
import io

import pytest
from rich.console import Console

from ahc.cli import main
from ahc.config import compose
from ahc.curriculum.demo import run_demo


def test_elo_beats_grid_on_the_synthetic_learner(tmp_path):
    # Half the default run (1500 iterations, ~3 s): the ordering below held for seeds 0–3
    # with margins of 0.15–0.16 in share and 0.21–0.51 in mean area (m/s·rad/s), with the
    # default 21-iteration settle delay (0.26–0.36 and 0.7–1.0 without it).
    cfg = compose(["+demo=synthetic", "demo.iterations=1500", f"demo.out={tmp_path}"])
    result = run_demo(cfg, console=Console(file=io.StringIO()), progress=False)
    rows = {r["curriculum"]: r for r in result.summary_rows()}
    elo, grid = rows["elo"], rows["grid"]
    assert elo["final_mastered_share"] < grid["final_mastered_share"]
    # Area under the command-area curve (mean over iterations) and the final area.
    assert elo["mean_area"] >= grid["mean_area"]
    assert elo["final_area"] >= grid["final_area"]
    t = result.traces["elo"]
    assert len(t.area) == 1500 and all(b >= a for a, b in zip(t.area, t.area[1:], strict=False))


def test_cli_writes_figures_and_csv(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:  # click's standalone mode exits, 0 on success
        main(
            [
                "curriculum-demo",
                "demo.iterations=40",
                "demo.rows=10",
                f"demo.out={tmp_path}",
                "curriculum.k=8",
            ]
        )
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "share on" in out and "elo" in out and "grid" in out
    for name in ("fig3_velocity_sampling.png", "fig7_command_area.png", "curves.csv", "vx_marginal.csv"):
        assert (tmp_path / name).stat().st_size > 0
    with (tmp_path / "curves.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 80 and {r["curriculum"] for r in rows} == {"elo", "grid"}
    with (tmp_path / "vx_marginal.csv").open() as f:
        marginal = list(csv.DictReader(f))
    for name in ("elo", "grid"):
        first_block = [
            float(r["share"]) for r in marginal if r["curriculum"] == name and r["iteration_start"] == "1"
        ]
        assert abs(sum(first_block) - 1.0) < 1e-9


def test_a_settle_delay_sets_the_elo_ratings_cycling(tmp_path):
    # The study's Elo runs cycle because a matchup settles ~21 iterations after it is sampled.
    # The demo must show the same: with that delay the policy rating swings far more than
    # without it, at the same K.
    import numpy as np

    swings = {}
    for delay in (0, 21):
        cfg = compose(
            ["+demo=synthetic", "demo.iterations=1000", f"demo.settle_delay={delay}", f"demo.out={tmp_path}"]
        )
        result = run_demo(cfg, console=Console(file=io.StringIO()), progress=False)
        r = np.array(result.traces["elo"].policy_rating[500:])
        trend = np.convolve(r, np.ones(101) / 101, mode="same")
        swings[delay] = float(np.ptp(np.percentile((r - trend)[50:-50], [5, 95])))
    assert swings[21] > 4 * swings[0], swings


def test_a_negative_settle_delay_is_refused(capsys):
    with pytest.raises(SystemExit) as info:
        main(["curriculum-demo", "demo.settle_delay=-1"])
    assert info.value.code == 2
    assert "demo.settle_delay=-1: must be an integer >= 0" in capsys.readouterr().err
