"""benchmarks/time_to_walk.py: the first checkpoint that walks, found with few evaluations."""

import pathlib

import pandas as pd
import pytest
from bench_helpers import load_benchmark

import ahc.eval.runner

time_to_walk = load_benchmark("time_to_walk")

CHECKPOINTS = list(range(10, 310, 10))  # 30 checkpoints, K = 10


def _run(root: pathlib.Path) -> pathlib.Path:
    """A run folder as `ahc train` leaves it with every checkpoint kept, as the script reads it."""
    run = root / "run"
    (run / "checkpoints").mkdir(parents=True)
    lines = ["[2026-12-21 19:43:58,000][ahc.train][INFO] - run folder /tmp/walk/run",
             "[2026-12-21 19:44:01,000][ahc.rollout][INFO] - collection step recorded as a CUDA graph"]  # fmt: skip
    for k in CHECKPOINTS:
        (run / "checkpoints" / f"iter_{k:06d}.pt").touch()
        lines.append(f"[2026-12-21 19:44:{1 + k // 10:02d},500][ahc][INFO] - train {k}/300  steps/s 440k")
    (run / "train.log").write_text("\n".join(lines) + "\n")
    # The first iteration holds a compile: 12 s of update, then 0.3 s + 0.1 s an iteration.
    pd.DataFrame({"iteration": range(1, 301), "env_steps": [196608 * i for i in range(1, 301)],
                  "collect_s": [0.3] * 300, "learn_s": [12.0] + [0.1] * 299}).to_csv(run / "metrics.csv", index=False)  # fmt: skip
    return run


@pytest.fixture
def fake_eval(monkeypatch):
    """ahc eval's tracking protocol as a policy that walks from iteration ``walks_from`` on."""
    state = {"walks_from": None, "evaluated": []}

    def evaluate(run, overrides, console=None):
        k = int(next(o for o in overrides if o.startswith("checkpoint=")).split("=")[1])
        state["evaluated"].append(k)
        ok = state["walks_from"] is not None and k >= state["walks_from"]
        (run / "eval").mkdir(exist_ok=True)
        pd.DataFrame({"rmse": [0.08 if ok else 0.4] * 4, "fell": [0] * 4}).to_csv(
            run / "eval" / "tracking.csv", index=False
        )

    monkeypatch.setattr(ahc.eval.runner, "evaluate", evaluate)
    return state


@pytest.mark.parametrize("walks_from", [10, 120, 150, 300])
def test_the_first_walking_checkpoint_in_a_few_evaluations(tmp_path, fake_eval, capsys, walks_from):
    fake_eval["walks_from"] = walks_from
    run = _run(tmp_path)
    assert time_to_walk.main([str(run), "--stride", "4"]) == 0
    out = capsys.readouterr().out
    # Iteration k's log line is at 19:44:(1 + k/10).5, `ahc train` started at 19:43:58.
    assert f"time to a walking Go2: {3.5 + walks_from / 10:.1f} s from `ahc train`" in out
    assert f"iteration {walks_from}\n" in out
    assert "first iteration: 12.3 s (update 12.0 s), the later ones 0.40 s" in out
    assert len(fake_eval["evaluated"]) <= len(CHECKPOINTS) // 4 + 4


def test_no_walking_checkpoint_is_said(tmp_path, fake_eval, capsys):
    run = _run(tmp_path)
    assert time_to_walk.main([str(run)]) == 1
    assert "no checkpoint met the criterion" in capsys.readouterr().out
    assert fake_eval["evaluated"][-1] == CHECKPOINTS[-1], "the last checkpoint is always tried"


def test_bad_stride_is_one_error_line(tmp_path, capsys):
    assert time_to_walk.main([str(_run(tmp_path)), "--stride", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --stride=0") and len(err.strip().splitlines()) == 1
