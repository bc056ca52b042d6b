"""benchmarks/learning_match.py: a speed lever is judged against the shipped setting's seed noise."""

import pathlib

import numpy as np
import pandas as pd
import pytest
from bench_helpers import load_benchmark

learning_match = load_benchmark("learning_match")


def _run(root: pathlib.Path, seed: int, returns: np.ndarray) -> None:
    """A run folder as `ahc train` leaves it, as far as the script reads it."""
    run = root / f"s{seed}"
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "config.yaml").write_text(f"seed: {seed}\n")
    pd.DataFrame({"iteration": np.arange(1, len(returns) + 1), "episode_return": returns}).to_csv(
        run / "metrics.csv", index=False
    )


def _learning(seed: int, offset: float = 0.0) -> np.ndarray:
    """A rising curve with per-iteration noise that a seed decides."""
    rng = np.random.default_rng(seed)
    return np.linspace(0.0, 10.0, 100) + offset + rng.normal(0.0, 1.0, 100)


def test_a_lever_that_only_reshuffles_noise_is_within_and_a_shifted_one_beyond(tmp_path, capsys):
    _run(tmp_path / "shipped", 0, _learning(0))
    _run(tmp_path / "shipped", 1, _learning(1))
    # Rounding differences: seed 0's run, nudged far less than another seed moves it.
    _run(tmp_path / "rounding", 0, _learning(0) + np.random.default_rng(7).normal(0.0, 0.2, 100))
    _run(tmp_path / "slower", 0, _learning(0, offset=-2.0))  # learns 2 return units behind
    assert learning_match.main([str(tmp_path / p) for p in ("shipped", "rounding", "slower")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "rounding seed 0" in out[1] and out[1].endswith("within seed noise")
    assert "slower seed 0" in out[2] and out[2].endswith("beyond seed noise")


def test_two_runs_of_one_seed_under_a_root_are_an_error(tmp_path, capsys):
    _run(tmp_path / "shipped", 0, _learning(0))
    _run(tmp_path / "shipped", 1, _learning(1))
    _run(tmp_path / "shipped" / "again", 1, _learning(2))
    with pytest.raises(SystemExit) as stop:
        learning_match.main([str(tmp_path / "shipped"), str(tmp_path / "shipped")])
    assert stop.value.code == 2 and capsys.readouterr().err.startswith("error: two runs of seed 1")


def test_one_shipped_seed_cannot_measure_seed_noise(tmp_path, capsys):
    _run(tmp_path / "shipped", 0, _learning(0))
    _run(tmp_path / "lever", 0, _learning(1))
    assert learning_match.main([str(tmp_path / "shipped"), str(tmp_path / "lever")]) == 2
    assert capsys.readouterr().err.startswith("error: ")
