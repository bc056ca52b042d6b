"""`ahc report` never mixes unlike runs: runs that differ in anything that defines an experiment
are rows of their own, and a metrics.csv with repeated or torn rows is not counted as it reads."""

import pandas as pd
import pytest
import yaml
from test_report import GATE_ON_POWER, SNAPS, ahc_like_eval, csv, write_run

from ahc.config import compose
from ahc.report import build_report
from ahc.report.settings import ReportSettings


@pytest.fixture(scope="module")
def composed():
    """(the default config, the report settings it gives)."""
    defaults = compose([], check=False)
    return defaults, ReportSettings.from_config(defaults)


def trained(root, name, overrides, *, seed, iterations, config=None):
    """A finished run of ``iterations`` with exactly ``overrides`` (what `ahc train` saved)."""
    n = iterations
    m = {"iteration": list(range(1, n + 1)), "episode_return": [float(seed)] * n, "active_area": [4.0] * n}
    run = write_run(root, name, [], seed=seed, iterations=n, metrics=m, snapshots=SNAPS,
                    eval=ahc_like_eval(seed % 2, GATE_ON_POWER[seed % 2]))  # fmt: skip
    (run / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump([*overrides, f"seed={seed}"]))
    if config:
        saved = yaml.safe_load((run / ".hydra" / "config.yaml").read_text())
        for key, value in config.items():
            node = saved
            *parents, leaf = key.split(".")
            for p in parents:
                node = node.setdefault(p, {})
            node[leaf] = value
        (run / ".hydra" / "config.yaml").write_text(yaml.safe_dump(saved))
    return run


def test_a_short_sweep_beside_a_long_run_is_two_rows(tmp_path, composed):
    defaults, settings = composed
    # The issue's folder: `ahc train -m seed=0,1 train.iterations=2` beside a 450-iteration run.
    for seed in (0, 1):
        trained(
            tmp_path, f"sweep/{seed}", ["experiment=quick", "train.iterations=2"], seed=seed, iterations=2
        )
    trained(tmp_path, "long", ["experiment=quick"], seed=0, iterations=450)
    rep = build_report(tmp_path, settings, defaults=defaults)
    assert {v.name: (v.seeds, [r.iterations for r in v.runs]) for v in rep.variants} == {
        "AHC (train.iterations=2)": ([0, 1], [2, 2]),
        "AHC (train.iterations=450)": ([0], [450]),
    }
    summary = csv(rep, "summary").set_index("variant")
    assert summary.loc["AHC (train.iterations=450)", "seeds"] == "0"
    assert summary.loc["AHC (train.iterations=2)", "final_reward_mean"] == pytest.approx(0.5)


def test_runs_alike_in_their_overrides_but_not_in_their_configs_are_told_apart(tmp_path, composed):
    defaults, settings = composed
    # Same overrides; one config differs in a key that trains differently (a default that
    # changed between the runs), one only in a key of report.ignore (how often it checkpointed).
    trained(tmp_path, "a", ["experiment=quick"], seed=0, iterations=3)
    trained(tmp_path, "b", ["experiment=quick"], seed=1, iterations=3, config={"train.checkpoint_every": 7})
    trained(tmp_path, "c", ["experiment=quick"], seed=2, iterations=3, config={"env.rewards.sigma_neg": 0.5})
    rep = build_report(tmp_path, settings, defaults=defaults)
    groups = {v.name: sorted(r.name for r in v.runs) for v in rep.variants}
    assert groups == {"AHC": ["a", "b"], "AHC (env.rewards.sigma_neg=0.5)": ["c"]}, groups


def metrics_run(root, name, text):
    run = trained(root, name, ["experiment=quick"], seed=0, iterations=3)
    (run / "metrics.csv").write_text(text)
    return run


HEADER = "iteration,episode_return,active_area\n"


def test_repeated_rows_are_refused_and_a_torn_last_row_is_not_a_finished_run(tmp_path, composed):
    defaults, settings = composed
    metrics_run(tmp_path, "good", HEADER + "1,0.0,4.0\n2,0.0,4.0\n3,0.0,4.0\n")
    # Two writers in one folder: every iteration twice (and a second header).
    metrics_run(tmp_path, "twice", HEADER + "1,9,4\n1,9,4\n2,9,4\n2,9,4\n3,9,4\n3,9,4\n")
    metrics_run(tmp_path, "two_headers", HEADER + "1,9,4\n" + HEADER + "1,9,4\n2,9,4\n3,9,4\n")
    # Killed while writing iteration 3: its row stops mid-number (it still parses as 0.9).
    metrics_run(tmp_path, "torn", HEADER + "1,0.0,4.0\n2,0.0,4.0\n3,0.0,4.")
    metrics_run(tmp_path, "short_row", HEADER + "1,0.0,4.0\n2,0.0\n3,0.0,4.0\n")
    rep = build_report(tmp_path, settings, defaults=defaults)
    issues = {(i.run, i.scope): i.reason for i in rep.issues}
    assert "repeats iteration(s) 1-3" in issues[("twice", "run")], issues
    assert "metrics.csv unreadable" in issues[("two_headers", "run")]
    assert "row 3 has 2 fields" in issues[("short_row", "run")]
    assert "last row is torn" in issues[("torn", "training")]
    assert issues[("torn", "partial")].startswith("trained 2/3 iterations")
    groups = {v.name: sorted(r.name for r in v.runs) for v in rep.variants}
    assert groups == {"AHC": ["good"], "AHC (unfinished)": ["torn"]}, groups
    training = csv(rep, "training")
    assert training[training.variant == "AHC"].reward_mean.max() == 0.0, "no 9s from the refused runs"


def test_the_committed_study_is_still_three_variants_of_three_seeds(composed):
    defaults, settings = composed
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[1] / "results" / "study"
    if not root.is_dir():
        pytest.skip("no committed study")
    from ahc.report.discovery import find_runs, load_run
    from ahc.report.variants import group_variants

    runs = [load_run(p, root, settings, []) for p in find_runs(root, exclude=root / "report")]
    from ahc.report.build import _namer

    variants = group_variants(runs, _namer(settings, defaults))
    assert [(v.name, v.seeds) for v in variants] == [
        ("AHC", [0, 1, 2]),
        ("AHC w/o", [0, 1, 2]),
        ("WTW", [0, 1, 2]),
    ]
    assert pd.Series([len(v.runs) for v in variants]).eq(3).all()


def test_ahc_evals_tables_mark_a_condition_where_most_trials_fell(composed):
    defaults, _ = composed
    """The issue's energy table: 266 ± 0 W, CoT 0.77 from the one trial of 16 that measured
    anything before falling. Now ×, in the tracking table too, and means over standing trials."""
    from rich.console import Console

    from ahc.eval.summary import print_table

    fell = [{"vx_cmd": 3.0, "payload_kg": 20.0, "trial": k, "power_w": 266.0 if k == 0 else float("nan"),
             "cot": 0.77 if k == 0 else float("nan"), "mean_speed": 0.1, "rmse": 2.0, "fell": 1}
            for k in range(16)]  # fmt: skip
    stood = [{**r, "vx_cmd": 1.0, "power_w": 100.0 + r["trial"] % 2, "cot": 0.5, "rmse": 0.1,
              "fell": int(r["trial"] == 0)} for r in fell]  # fmt: skip
    for name in ("energy", "tracking"):
        console = Console(record=True, width=200)
        print_table(console, name, fell + stood, defaults.eval[name], 1.0, defaults.report)
        text = console.export_text()
        lines = {ln.split("│")[1].strip(): ln for ln in text.splitlines() if ln.count("│") > 2}
        assert "×" in lines["3"] and "266" not in text and "0.77" not in text, text
        if name == "energy":  # the standing trials' mean, the fallen one left out
            assert "101 ± 0" in lines["1"] or "100 ± 0" in lines["1"], text
            assert "×" not in lines["1"]
        assert "× where more than 50% fell" in " ".join(text.split())


def test_eval_capacity_tables_merge_the_payloads_where_every_trial_failed(composed):
    """A 0–60 kg grid on a policy that fails from 13 kg prints 48 identical rows: the first
    all-failed payload stays, the ones above it become one row with the trials summed."""
    defaults, _ = composed
    from rich.console import Console

    from ahc.eval.summary import print_table

    def trial(p, k, failed):
        return {"payload_kg": float(p), "trial": k, "max_speed": 0.0 if failed else 1.0, "fell": int(failed),
                "torque_limited": 0, "mean_speed": 0.0 if failed else 0.8, "failed": int(failed)}  # fmt: skip

    # 11 kg: one trial of 4 fails (not every one), 12 kg all, 13 kg three of four, 14-60 all.
    rows = [trial(p, k, p >= 14 or p == 12 or (p == 11 and k == 0) or (p == 13 and k < 3))
            for p in range(61) for k in range(4)]  # fmt: skip
    for name in ("max_speed", "max_payload"):
        console = Console(record=True, width=200)
        print_table(console, name, rows, defaults.eval[name], 1.0, defaults.report)
        lines = [ln for ln in console.export_text().splitlines() if ln.count("│") > 2]
        labels = [x for x in (ln.split("│")[1].strip() for ln in lines) if x and x[0].isdigit()]
        assert labels == [f"{p}" for p in range(15)] + ["15–60"], labels
        merged = next(ln for ln in lines if "15–60" in ln)
        assert "184/184" in merged  # 46 payloads × 4 trials, summed, not one payload's
