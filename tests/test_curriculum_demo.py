"""`ahc curriculum-demo`: the Elo curriculum wastes fewer samples and grows the area as fast."""

import csv
import io

import pytest
from rich.console import Console

from ahc.cli import main
from ahc.config import compose
from ahc.curriculum.demo import run_demo


def test_elo_keeps_more_samples_at_the_frontier_than_grid(tmp_path):
    # The study's 394 matchups an iteration for the demo's 3000 iterations (~25 s), with the
    # default, delay-stable K (benchmarks/elo_delay.py): Elo put 33 % of its samples on cells
    # neither mastered nor hopeless (p in [0.02, 0.98]) and 7 % on hopeless ones, the grid
    # curriculum 18 % and 19 % (seeds 0–2; the first study's K = 64 cycles and puts 22–24 % on
    # hopeless cells). In the first 1500 iterations at 256 matchups the two were even.
    import numpy as np

    cfg = compose(["+demo=synthetic", "demo.envs_per_iteration=394", f"demo.out={tmp_path}"])
    result = run_demo(cfg, console=Console(file=io.StringIO()), progress=False)
    share = {}
    for name, t in result.traces.items():
        hopeless = float(np.mean(t.hopeless_share))
        share[name] = (1.0 - float(np.mean(t.mastered_share)) - hopeless, hopeless)
    assert share["elo"][0] > share["grid"][0] + 0.08, share
    assert share["elo"][1] < 0.5 * share["grid"][1], share
    t = result.traces["elo"]
    assert len(t.area) == 3000 and all(b >= a for a, b in zip(t.area, t.area[1:], strict=False))
    assert t.area[-1] >= result.traces["grid"].area[-1]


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
            [
                "+demo=synthetic",
                "demo.iterations=1000",
                f"demo.settle_delay={delay}",
                f"demo.out={tmp_path}",
                "curriculum.k=64",  # the first study's K (the default is chosen not to cycle)
            ]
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


def _policy_rating(overrides, iterations=2000):
    """The Elo curriculum's policy rating on the synthetic learner at training's scale: the study's
    394 matchups an iteration, each settling a segment (21 iterations) after it was sampled."""
    import torch

    from ahc.curriculum.demo import GATE_STREAM, LEARNER_STREAM, SyntheticLearner, demo_delay, simulate
    from ahc.curriculum.factory import (
        VELOCITY_STREAM,
        build_grid,
        build_payload_curriculum,
        elo_schedule,
        velocity_curriculum_from,
    )
    from ahc.placement import stream_seed

    cfg = compose(
        ["+demo=synthetic", "demo.envs_per_iteration=394", f"demo.iterations={iterations}", *overrides]
    )
    grid = build_grid(cfg, "cpu")
    cur = velocity_curriculum_from(
        cfg.curriculum, grid, seed=stream_seed(0, VELOCITY_STREAM), schedule=elo_schedule(cfg.curriculum, cfg)
    )
    learner = SyntheticLearner(grid, cfg.demo.learner, seed=stream_seed(0, LEARNER_STREAM))
    edges = torch.linspace(-2.0, 4.0, 13, dtype=torch.float64)
    t = simulate(
        cur, learner, cfg.demo, edges, "elo", lambda: None, build_payload_curriculum(cfg, "cpu", gate_share=0.0),
        delay=demo_delay(cfg), seed=stream_seed(0, GATE_STREAM),
    )  # fmt: skip
    return t.policy_rating


def test_the_default_elo_update_does_not_cycle_at_trainings_delay():
    # The first study's K = 64, updated every iteration, cycles (swing ~1400 points,
    # autocorrelation ~0.6 at a lag of ~75, benchmarks/elo_delay.py); the default K does not.
    import numpy as np

    from ahc.eval.curriculum_check import periodic, rating_cycle

    first = rating_cycle(np.array(_policy_rating(["curriculum.k=64"])[500:]))
    default = rating_cycle(np.array(_policy_rating([])[500:]))
    assert periodic(first) and first["swing"] > 500 and first["autocorrelation"] > 0.5, first
    assert not periodic(default) and default["swing"] < 50, default
