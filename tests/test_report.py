"""`ahc report` on synthetic run folders with known metrics: tables by hand, figures, skipped runs."""

import math
import pathlib
import shutil
import struct

import numpy as np
import pandas as pd
import pytest
import torch
import yaml

from ahc.config import compose
from ahc.report import build_report
from ahc.report.settings import ReportSettings
from ahc.report.variants import SELF_NAMED_GROUPS

# Keys every synthetic run carries alike: sizes they share, and run_root, which `ahc report` ignores.
SIZING = ["experiment=quick", "env.num_envs=6", "train.iterations=3", "run_root=/elsewhere"]
VX_EDGES = [-1.0, 0.0, 1.0, 2.0]


@pytest.fixture(scope="module")
def defaults():
    return compose([], check=False)


@pytest.fixture(scope="module")
def settings(defaults):
    return ReportSettings.from_config(defaults)


def write_run(
    root, name, overrides, *, seed, curriculum="elo", iterations=3, metrics=None, snapshots=None, eval=None
):
    """A run folder as `ahc train` + `ahc eval` leave it (no .hydra/hydra.yaml: the report must
    recompose the group choices from overrides.yaml)."""
    run = pathlib.Path(root) / name
    (run / ".hydra").mkdir(parents=True)
    cfg = {"seed": seed, "train": {"iterations": iterations}, "curriculum": {"name": curriculum}}
    if curriculum == "elo":
        cfg["curriculum"]["k"] = "auto"  # today's default, as a run's saved config has it
    (run / ".hydra" / "config.yaml").write_text(yaml.safe_dump(cfg))
    (run / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump([*SIZING, f"seed={seed}", *overrides]))
    pd.DataFrame(metrics).to_csv(run / "metrics.csv", index=False)
    (run / "curriculum").mkdir()
    for it, totals, stage in snapshots or []:
        snap = {
            "name": curriculum,
            "iteration": it,
            "vx_edges": torch.tensor(VX_EDGES, dtype=torch.float64),
            "wz_edges": torch.tensor([-1.0, 0.0, 1.0], dtype=torch.float64),
            "active": torch.ones(3, 2, dtype=torch.bool),
            "probabilities": torch.full((3, 2), 1 / 6, dtype=torch.float64),
            "vx_marginal": torch.tensor([0.25, 0.5, 0.25], dtype=torch.float64),
            "vx_counts_iteration": torch.zeros(3, dtype=torch.float64),
            "vx_counts_total": torch.tensor(totals, dtype=torch.float64),
            "wins": torch.zeros(3, 2, dtype=torch.float64),
            "games": torch.zeros(3, 2, dtype=torch.float64),
            "active_area": torch.tensor(1.5, dtype=torch.float64),
            "policy_rating": torch.tensor(1000.0, dtype=torch.float64),
            "mean_win_rate": torch.tensor(0.5, dtype=torch.float64),
            "max_vx": torch.tensor(1.9, dtype=torch.float64),
            "payload_stage": stage,
            "env_steps": 48 * it,
        }
        torch.save(snap, run / "curriculum" / f"iter_{it:06d}.pt")
    if eval is not None:
        (run / "eval").mkdir()
        for file, rows in eval.items():
            pd.DataFrame(rows).to_csv(run / "eval" / file, index=False)
        (run / "eval" / "eval.json").write_text("{}")
    return run


def max_speed(rows):
    """rows: {payload: ([max_speed per trial], [fell per trial])}."""
    return [
        {"payload_kg": p, "trial": t, "max_speed": s, "fell": f}
        for p, (speeds, fells) in rows.items()
        for t, (s, f) in enumerate(zip(speeds, fells, strict=True))
    ]


def per_cell(rows, metric_cols, fail="fell"):
    """rows: {(vx, payload): [(metrics..., fail) per trial]}."""
    out = []
    for (vx, p), trials in rows.items():
        for t, values in enumerate(trials):
            out.append(
                {
                    "vx_cmd": vx,
                    "payload_kg": p,
                    "trial": t,
                    **dict(zip(metric_cols, values[:-1], strict=True)),
                    fail: values[-1],
                }
            )
    return out


def max_payload(rows):
    return [
        {"payload_kg": p, "trial": t, "mean_speed": s, "failed": f}
        for p, (speeds, fails) in rows.items()
        for t, (s, f) in enumerate(zip(speeds, fails, strict=True))
    ]


def energy_rows(powers):
    """powers: {(vx, payload): W} -> two identical trials, CoT = P / 100, speed 0.9 vx."""
    return per_cell(
        {k: [(w, w / 100, 0.9 * k[0], 0)] * 2 for k, w in powers.items()}, ["power_w", "cot", "mean_speed"]
    )


# (3 m/s, 12 kg), the paper's real-robot condition, is outside report.energy_speeds: it gives a
# mean speed for the headline table but must not enter the gate's average saving.
GATE_OFF_POWER = {
    0: {(1, 0): 100, (1, 10): 150, (2, 0): 200, (2, 10): 300, (3, 12): 400},
    1: {(1, 0): 120, (1, 10): 170, (2, 0): 220, (2, 10): 320, (3, 12): 400},
}
# AHC draws 80 % of AHC w/o's power but for one cell (2 m/s, 10 kg) where it draws about half.
GATE_ON_POWER = {
    0: {(1, 0): 80, (1, 10): 120, (2, 0): 160, (2, 10): 150, (3, 12): 100},
    1: {(1, 0): 96, (1, 10): 136, (2, 0): 176, (2, 10): 166, (3, 12): 100},
}


TRACK_CELLS = [(1, 0), (1, 10), (2, 0), (2, 10), (3, 12)]


def ahc_like_eval(seed, power):
    speeds = {
        0: {0: ([2.0, 2.2], [0, 0]), 10: ([1.4, 1.6], [0, 1]), 20: ([0.0, 0.0], [1, 1])},
        1: {0: ([2.4, 2.6], [0, 0]), 10: ([1.8, 2.0], [0, 0]), 20: ([0.0, 1.0], [1, 0])},
    }[seed]
    rmse = 0.1 if seed == 0 else 0.2
    return {
        "max_speed.csv": max_speed(speeds),
        "tracking.csv": per_cell({(v, p): [(rmse, 0)] * 2 for v, p in TRACK_CELLS}, ["rmse"]),
        "energy.csv": energy_rows(power),
        "max_payload.csv": max_payload(
            {
                13: ([0.9 - 0.1 * seed] * 2, [0, 0]),
                14: ([0.9 - 0.1 * seed] * 2, [0, 0]),
                15: ([0.9 - 0.1 * seed] * 2, [0, 0]),
            }
        ),
    }


def wtw_eval(seed):
    p0 = [1.0, 1.2] if seed == 0 else [1.4, 1.6]
    track = {(v, p): [(0.3, 0)] * 2 for v in (1, 2) for p in (0, 10)}
    track[(2, 10)] = [(0.9, 1), (0.5, 0)] if seed == 0 else [(0.7, 1), (0.7, 1)]
    mp14 = ([0.1, 0.7], [1, 0]) if seed == 0 else ([0.0, 0.0], [1, 1])
    return {
        "max_speed.csv": max_speed({0: (p0, [0, 0]), 10: ([0.0, 0.0], [1, 1]), 20: ([0.0, 0.0], [1, 1])}),
        "tracking.csv": per_cell(track, ["rmse"]),
        "energy.csv": energy_rows(GATE_OFF_POWER[seed]),
        "max_payload.csv": max_payload({13: ([0.8, 0.8], [0, 0]), 14: mp14, 15: ([0.0, 0.0], [1, 1])}),
    }


def metrics(rewards, areas):
    return {
        "iteration": [1, 2, 3],
        "env_steps": [48, 96, 144],
        "episode_return": rewards,
        "active_area": areas,
    }


SNAPS = [(1, [0, 10, 0], 1), (2, [0, 15, 5], 1), (3, [2, 20, 10], 2)]
# WTW: no command sampled in the second window: that column falls back to vx_marginal.
SNAPS_EMPTY = [(1, [0, 10, 0], 1), (2, [0, 10, 0], 1), (3, [2, 20, 10], 1)]


def make_study(root):
    """AHC, AHC w/o and WTW (once by its groups, once as variant=wtw), two seeds each."""
    for seed in (0, 1):
        r = [1.0, 2.0, 3.0] if seed == 0 else [3.0, 4.0, 5.0]
        a = [4.0, 4.0, 6.0] if seed == 0 else [4.0, 6.0, 8.0]
        write_run(
            root,
            f"ahc_s{seed}",
            # The time limit of the call that last trained it (study.sh sets one per call).
            [f"train.time_limit_s={500 + seed}"],
            seed=seed,
            metrics=metrics(r, a),
            snapshots=SNAPS,
            eval=ahc_like_eval(seed, GATE_ON_POWER[seed]),
        )
        write_run(
            root,
            f"nested/wo_s{seed}",
            ["gate=off"],
            seed=seed,
            metrics=metrics(r, a),
            snapshots=SNAPS,
            eval=ahc_like_eval(seed, GATE_OFF_POWER[seed]),
        )
    wtw = {0: ["curriculum=grid", "gate=off", "payload=fixed", "success.rule=wtw"], 1: ["variant=wtw"]}
    for seed in (0, 1):
        write_run(
            root,
            f"wtw_s{seed}",
            wtw[seed],
            seed=seed,
            curriculum="grid",
            metrics=metrics([0.0, 1.0, 1.0], [4.0, 4.0, 4.0]),
            snapshots=SNAPS_EMPTY,
            eval=wtw_eval(seed),
        )


@pytest.fixture(scope="module")
def study(tmp_path_factory, settings, defaults):
    root = tmp_path_factory.mktemp("study")
    make_study(root)
    return build_report(root, settings, defaults=defaults)


def csv(rep, name):
    return pd.read_csv(rep.out / f"{name}.csv")


def test_variants_are_named_from_the_overrides_that_differ(study):
    assert [v.name for v in study.variants] == ["AHC", "AHC w/o", "WTW"]
    assert [len(v.runs) for v in study.variants] == [2, 2, 2]
    assert [v.seeds for v in study.variants] == [[0, 1]] * 3
    # Seed, run_root and the time limit are ignored; the sizes are the same in every run; WTW's success rule,
    # set by an override in one seed and by variant=wtw in the other, is told apart from AHC's.
    assert study.differing == ["curriculum", "gate", "payload", "success.rule"]
    assert not study.issues


def test_max_speed_table_by_hand(study):
    t = csv(study, "max_speed_vs_payload")
    s = math.sqrt(0.08)  # sample std of two per-run means 0.4 apart
    expected = pd.DataFrame(
        {
            "variant": ["AHC"] * 3 + ["AHC w/o"] * 3 + ["WTW"] * 3,
            "payload_kg": [0, 10, 20] * 3,
            # AHC at 10 kg: seed 0's second trial fell after reaching 1.6 m/s, so it did not carry the
            # load: seed 0 gives 1.4, seed 1 1.9. At 20 kg seed 0 failed both trials (fell at 0 m/s),
            # seed 1 one: only its 1.0 m/s counts.
            "max_speed_mean": [2.3, 1.65, 1.0] * 2 + [1.3, np.nan, np.nan],
            "max_speed_std": [s, math.sqrt(0.125), np.nan] * 2 + [s, np.nan, np.nan],
            "failure_rate": [0.0, 0.25, 0.75] * 2 + [0.0, 1.0, 1.0],
            "fell_rate": [0.0, 0.25, 0.75] * 2 + [0.0, 1.0, 1.0],
            "failed": [False, False, True] * 2 + [False, True, True],
            "n_runs": [2] * 9,
            "n_trials": [4] * 9,
        }
    )
    pd.testing.assert_frame_equal(t, expected, check_dtype=False, atol=1e-6)


def test_table2_by_hand_with_the_failure_rule(study):
    t = csv(study, "table2_max_payload")
    ahc = t[t.variant == "AHC"]
    assert ahc.mean_speed_mean.tolist() == pytest.approx([0.85] * 3)
    assert ahc.mean_speed_std.tolist() == pytest.approx([math.sqrt(0.005)] * 3)
    assert not ahc.failed.any()
    wtw = t[t.variant == "WTW"].set_index("payload_kg")
    # 14 kg: seed 0 finished one trial of two (0.7 m/s), seed 1 none: failure rate 0.75 > 0.5.
    assert wtw.loc[14, "failure_rate"] == pytest.approx(0.75) and wtw.loc[14, "failed"]
    assert wtw.loc[14, "mean_speed_mean"] == pytest.approx(0.7) and math.isnan(wtw.loc[14, "mean_speed_std"])
    assert wtw.loc[13, "mean_speed_mean"] == pytest.approx(0.8) and not wtw.loc[13, "failed"]
    summary = csv(study, "summary").set_index("variant")
    assert summary.loc["AHC", "table2_capacity_kg"] == 15 and summary.loc["WTW", "table2_capacity_kg"] == 13
    # AHC finished every tested payload: 15 kg is only what was tested.
    assert (
        summary.loc["AHC", "table2_capacity_lower_bound"]
        and not summary.loc["WTW", "table2_capacity_lower_bound"]
    )
    md = (study.out / "report.md").read_text()
    assert (
        "| payload capacity at 1 m/s (Table II), AHC | 19 kg (real robot) | ≥ 15 kg (no failure in the tested range) |"
        in md
    )
    assert "| payload capacity at 1 m/s (Table II), WTW | 17 kg (real robot) | 13 kg |" in md


def test_tracking_table_by_hand(study):
    t = csv(study, "tracking_rmse").set_index(["variant", "vx_cmd", "payload_kg"])
    assert t.loc[("AHC", 1, 0), "rmse_mean"] == pytest.approx(0.15)
    assert t.loc[("AHC", 1, 0), "rmse_std"] == pytest.approx(math.sqrt(0.005))
    cell = t.loc[("WTW", 2, 10)]
    assert cell.rmse_mean == pytest.approx(0.5) and cell.failure_rate == pytest.approx(0.75) and cell.failed
    assert t.loc[("WTW", 1, 0), "rmse_std"] == pytest.approx(0.0)


def test_a_variant_that_does_not_track_saves_no_power():
    """The gate's saving is compared only where both variants ran >= report.tracked_fraction of
    the command: AHC drawing 40 % less at a condition where it stands is no saving."""
    import pandas as pd

    from ahc.report.aggregate import add_gate_saving
    from ahc.report.variants import Variant

    rows = []
    for name, power, speed in (("AHC", 60.0, 0.1), ("AHC w/o", 100.0, 0.95)):
        rows.append(
            {
                "variant": name,
                "vx_cmd": 1.0,
                "payload_kg": 10.0,
                "power_w_mean": power,
                "mean_speed_mean": speed,
                "failed": False,
            }
        )
    energy = pd.DataFrame(rows)
    variants = [
        Variant(n, {}, {"curriculum": "elo", "gate": g}) for n, g in (("AHC", "on"), ("AHC w/o", "off"))
    ]
    assert add_gate_saving(energy, variants, 0.8)["power_vs_gate_off_pct"].isna().all()
    walking = energy.assign(mean_speed_mean=[0.9, 0.95])
    assert add_gate_saving(walking, variants, 0.8).loc[0, "power_vs_gate_off_pct"] == pytest.approx(-40.0)


def test_energy_and_the_gates_power_saving_by_hand(study):
    t = csv(study, "energy").set_index(["variant", "vx_cmd", "payload_kg"])
    assert t.loc[("AHC w/o", 1, 0), "power_w_mean"] == pytest.approx(110)
    assert t.loc[("AHC w/o", 1, 0), "power_w_std"] == pytest.approx(math.sqrt(200))
    assert t.loc[("AHC", 1, 0), "cot_mean"] == pytest.approx(0.88)
    assert t.loc[("AHC", 2, 10), "power_vs_gate_off_pct"] == pytest.approx((158 / 310 - 1) * 100)
    assert t.loc[("AHC", 1, 10), "power_vs_gate_off_pct"] == pytest.approx(-20.0)
    assert t.loc["AHC w/o", "power_vs_gate_off_pct"].isna().all(), "only a gated variant has a gate-off twin"
    (saving,) = study.savings
    assert (saving.variant, saving.baseline, saving.n_conditions) == ("AHC", "AHC w/o", 4)
    assert saving.average_pct == pytest.approx((3 * -20.0 + (158 / 310 - 1) * 100) / 4)
    assert saving.peak_pct == pytest.approx((158 / 310 - 1) * 100)
    assert t.loc[("AHC", 3, 12), "power_vs_gate_off_pct"] == pytest.approx(-75.0), (
        "in the CSV, not the average"
    )
    summary = csv(study, "summary").set_index("variant")
    assert summary.loc["AHC", "real_robot_condition_mean_speed"] == pytest.approx(2.7)
    assert summary.loc["AHC", "real_robot_condition_rmse"] == pytest.approx(0.15)
    assert math.isnan(summary.loc["WTW", "real_robot_condition_rmse"]), "WTW's tracking has no (3 m/s, 12 kg)"


def test_training_table_by_hand(study):
    t = csv(study, "training").set_index(["variant", "iteration"])
    row = t.loc[("AHC", 1)]
    assert (row.reward_mean, row.command_area_mean, row.command_area_std, row.n_runs) == pytest.approx(
        (2.0, 4.0, 0.0, 2)
    )
    assert row.reward_std == pytest.approx(math.sqrt(2))
    assert t.loc[("AHC", 3), "command_area_mean"] == pytest.approx(7.0)
    summary = csv(study, "summary").set_index("variant")
    assert summary.loc["AHC", "final_reward_mean"] == pytest.approx(4.0)
    # max_speed capacities: seed 0 fails at 20 kg (10 kg), seed 1 never fails (20 kg, a lower bound).
    assert summary.loc["AHC", "sim_max_payload_kg_mean"] == pytest.approx(15.0)
    assert summary.loc["AHC", "sim_max_payload_kg_std"] == pytest.approx(math.sqrt(50))
    assert summary.loc["AHC", "sim_max_payload_lower_bound"]
    assert (summary.loc["AHC", "sim_max_payload_runs"], summary.loc["AHC", "sim_max_payload_bound_runs"]) == (
        2,
        1,
    )
    assert summary.loc["WTW", "sim_max_payload_kg_mean"] == pytest.approx(0.0)
    # The mean is a bound, but seed 0 did fail: the headline must not say "no failure".
    md = (study.out / "report.md").read_text()
    assert "≥ 15.0 ± 7.1 kg (1 of 2 seeds had no failure in the tested range) |" in md


def test_fig3_windows_from_the_snapshot_totals(study):
    # Last window [2, 5, 5] of 12 samples; v_x column centres -0.5, 0.5, 1.5.
    assert study.sampling["AHC"]["mean_vx"] == pytest.approx((-0.5 * 2 + 0.5 * 5 + 1.5 * 5) / 12)
    assert study.sampling["AHC"]["empty"] == 0
    assert (study.sampling["WTW"]["empty"], study.sampling["WTW"]["windows"]) == (2, 6)


def _png_size(path: pathlib.Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path.name} is not a PNG"
    return struct.unpack(">II", data[16:24])


def _inked(path: pathlib.Path) -> float:
    """Fraction of pixels that are not (near) white: a "no data" placeholder is < 1 %."""
    import matplotlib.image

    rgb = matplotlib.image.imread(path)[..., :3]
    return float((rgb.min(axis=2) < 0.9).mean())


def test_every_figure_and_table_is_written(study):
    for name in ("fig3_velocity_sampling", "fig5_agility", "fig6_energy", "fig7_training"):
        w, h = _png_size(study.out / f"{name}.png")
        assert w > 300 and h > 200, name
        assert _inked(study.out / f"{name}.png") > 0.02, f"{name} drew no data"
    for name in (
        "table2_max_payload",
        "max_speed_vs_payload",
        "tracking_rmse",
        "energy",
        "training",
        "summary",
    ):
        assert len(csv(study, name)) > 0, name
    md = (study.out / "report.md").read_text()
    for fig in ("fig3_velocity_sampling.png", "fig5_agility.png", "fig6_energy.png", "fig7_training.png"):
        assert f"]({fig})" in md
    assert "21 kg" in md and "-20.5 %" in md and "2.20 m/s" in md and "1.53 m/s" in md
    assert "| AHC | 0.88 | 0.88 | 0.90 | 0.87 | 0.90 | 0.84 | 0.88 | × |" in md, (
        "Table II as the paper gives it"
    )
    assert "-27.3 %" in md, "the gate's average power change"


@pytest.fixture(scope="module")
def broken(tmp_path_factory, settings, defaults, study):
    """The study plus runs that are corrupt or partial, each in its own way."""
    root = tmp_path_factory.mktemp("broken")
    shutil.copytree(study.root, root, dirs_exist_ok=True, ignore=shutil.ignore_patterns("report"))
    m = metrics([1.0, 1.0, 1.0], [1.0, 1.0, 1.0])
    bad = write_run(root, "bad_metrics", ["curriculum.k=16"], seed=5, metrics=m)
    (bad / "metrics.csv").write_bytes(b"\x00\xff garbage\n\x01")
    bad = write_run(root, "bad_yaml", ["curriculum.k=16"], seed=6, metrics=m)
    (bad / ".hydra" / "config.yaml").write_text("seed: [unclosed\n")
    bad = write_run(root, "bad_snapshot", ["curriculum.k=16"], seed=7, metrics=m, snapshots=SNAPS)
    (bad / "curriculum" / "iter_000002.pt").write_bytes(b"torn")
    bad = write_run(
        root, "bad_eval", ["curriculum.k=16"], seed=8, metrics=m, eval=ahc_like_eval(0, GATE_ON_POWER[0])
    )
    (bad / "eval" / "energy.csv").write_text("vx_cmd,payload_kg\n1,0\n")
    write_run(  # stopped after 2 of its 3 iterations (its config plans what the others' do)
        root,
        "partial",
        ["curriculum.k=16"],
        seed=9,
        metrics={k: v[:2] for k, v in m.items()},
        eval=ahc_like_eval(0, GATE_ON_POWER[0]),
    )
    failed = write_run(root, "failed_job", ["curriculum.k=16"], seed=10, metrics=m)
    (failed / "FAILED").write_text("RuntimeError: simulated failure\n\ntraceback…\n")
    empty = write_run(root, "no_iterations", ["curriculum.k=16"], seed=11, metrics={"iteration": []})
    (empty / "metrics.csv").write_text("iteration,episode_return\n")
    return build_report(root, settings, defaults=defaults)


def test_corrupt_and_partial_runs_are_listed_not_fatal(broken, study):
    issues = {(i.run, i.scope): i.reason for i in broken.issues}
    assert "metrics.csv unreadable" in issues[("bad_metrics", "run")]
    assert ".hydra/config.yaml unreadable" in issues[("bad_yaml", "run")]
    assert "no metrics.csv" not in str(issues) and "has no iterations" in issues[("no_iterations", "run")]
    assert "iter_000002.pt" in issues[("bad_snapshot", "fig3")]
    assert (
        "eval/energy.csv unreadable" in issues[("bad_eval", "eval")]
        and "missing column" in issues[("bad_eval", "eval")]
    )
    assert issues[("partial", "partial")] == "trained 2/3 iterations (reported apart, marked unfinished)"
    assert ("partial", "eval") not in issues, "its eval results are reported, not dropped"
    assert issues[("failed_job", "job")] == "job failed: RuntimeError: simulated failure"
    md = (broken.out / "report.md").read_text()
    for run, reason in (("bad_metrics", "metrics.csv unreadable"), ("failed_job", "simulated failure")):
        assert any(run in line and reason in line for line in md.splitlines()), run
    # The readable parts still count: k=16 runs form one more variant with their training curves.
    names = [v.name for v in broken.variants]
    assert names == ["AHC", "AHC w/o", "WTW", "AHC (curriculum.k=16)", "AHC (curriculum.k=16) (unfinished)"]
    k16, unfinished = broken.variants[-2:]
    assert sorted(r.name for r in k16.runs) == ["bad_eval", "bad_snapshot", "failed_job"]
    assert [r.name for r in unfinished.runs] == ["partial"]
    # Counted once per run, alike in report.md and the terminal summary.
    md = (broken.out / "report.md").read_text()
    counts = "3 run(s) skipped, 4 with parts left out or unfinished"
    assert counts in md
    from rich.console import Console

    from ahc.report.build import print_summary

    console = Console(record=True, width=400)
    print_summary(broken, console)
    assert counts in console.export_text()
    # ... and nothing of the broken runs leaks into the study's numbers.
    for name in ("max_speed_vs_payload", "tracking_rmse", "training"):
        t = csv(broken, name)
        pd.testing.assert_frame_equal(
            t[t.variant.isin(["AHC", "AHC w/o", "WTW"])].reset_index(drop=True), csv(study, name)
        )
    t2 = csv(broken, "table2_max_payload")
    assert set(t2[t2.variant == "AHC (curriculum.k=16)"].n_runs) == {1}, (
        "bad_eval's table2 counts, partial's does not"
    )
    assert set(t2[t2.variant == "AHC (curriculum.k=16) (unfinished)"].n_runs) == {1}, (
        "the unfinished run's own rows"
    )
    assert "| AHC (curriculum.k=16) (unfinished) |" in md
    energy = csv(broken, "energy")
    assert "AHC (curriculum.k=16)" not in set(energy.variant)


def test_report_cli_prints_a_summary_and_exits_2_on_a_bad_folder(study, tmp_path, capsys):
    from ahc.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["report", str(study.root), "report.out=report_cli"])
    assert exc.value.code in (0, None)
    out = capsys.readouterr().out
    assert "AHC w/o" in out and "report_cli" in out
    assert (study.root / "report_cli" / "report.md").is_file()
    with pytest.raises(SystemExit) as exc:
        main(["report", str(tmp_path / "nothing")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1


def test_figures_without_eval_are_still_written(tmp_path, settings, defaults):
    write_run(
        tmp_path,
        "only_training",
        [],
        seed=0,
        metrics=metrics([1.0, 2.0, 3.0], [4.0, 4.0, 6.0]),
        snapshots=SNAPS,
    )
    rep = build_report(tmp_path, settings, defaults=defaults)
    assert [(i.scope, i.reason) for i in rep.issues] == [
        ("eval", "no eval/ (run `ahc eval RUN`); training curves only")
    ]
    for name in ("fig5_agility", "fig6_energy"):
        _png_size(rep.out / f"{name}.png")
        assert _inked(rep.out / f"{name}.png") < 0.02, "a placeholder saying what is missing"
    assert _inked(rep.out / "fig7_training.png") > 0.02
    assert len(csv(rep, "training")) == 3 and csv(rep, "energy").empty


def test_max_speed_failure_needs_motion_and_no_fall():
    import pandas as pd

    from ahc.report.discovery import PROTOCOLS

    df = pd.DataFrame(
        {
            "payload_kg": [20.0] * 4,
            "trial": [0, 1, 2, 3],
            # stood still; fell before moving; moved then fell at the top of the ramp; moved
            "max_speed": [0.05, 0.0, 0.9, 1.2],
            "fell": [0, 1, 1, 0],
        }
    )
    failed = PROTOCOLS["max_speed"].failed(df, min_speed=0.2)
    assert failed.tolist() == [True, True, True, False]


def test_an_eval_folder_that_mixes_checkpoints_is_flagged(tmp_path, settings, defaults):
    import json

    run = write_run(
        tmp_path, "mixed", [], seed=0, metrics=metrics([1.0, 2.0, 3.0], [4.0, 4.0, 6.0]), snapshots=SNAPS,
        eval=ahc_like_eval(0, GATE_ON_POWER[0]),
    )  # fmt: skip
    protocols = {n: {"checkpoint_iteration": 3} for n in ("max_speed", "tracking", "energy", "max_payload")}
    (run / "eval" / "eval.json").write_text(json.dumps({"protocols": protocols}))
    assert not build_report(tmp_path, settings, defaults=defaults).issues
    protocols["tracking"]["checkpoint_iteration"] = 2
    (run / "eval" / "eval.json").write_text(json.dumps({"protocols": protocols}))
    (issue,) = build_report(tmp_path, settings, defaults=defaults).issues
    assert issue.scope == "eval" and "mixes checkpoints" in issue.reason and "tracking at 2" in issue.reason


def test_an_unfinished_run_counts_as_a_seed_without_require_complete(tmp_path, settings, defaults):
    import dataclasses

    m = metrics([1.0, 2.0, 3.0], [4.0, 4.0, 6.0])
    for seed, trained in ((0, 3), (1, 2)):  # both planned 3 iterations; seed 1 stopped after 2
        write_run(
            tmp_path, f"s{seed}", [], seed=seed, metrics={k: v[:trained] for k, v in m.items()},
            snapshots=SNAPS, eval=ahc_like_eval(seed, GATE_ON_POWER[0]),
        )  # fmt: skip
    apart = build_report(tmp_path, settings, defaults=defaults)
    assert [(v.name, [r.name for r in v.runs]) for v in apart.variants] == [
        ("AHC", ["s0"]),
        ("AHC (unfinished)", ["s1"]),
    ]
    assert "unfinished" not in " ".join(apart.differing), "said by the name, not a settings column"
    together = build_report(
        tmp_path, dataclasses.replace(settings, require_complete=False, out="r2"), defaults=defaults
    )
    assert [(v.name, sorted(r.name for r in v.runs)) for v in together.variants] == [("AHC", ["s0", "s1"])]
    assert set(csv(together, "table2_max_payload").n_runs) == {2}


def test_gzipped_csvs_are_read_like_plain_ones(tmp_path, settings, defaults):
    import gzip

    m = metrics([1.0, 2.0, 3.0], [4.0, 4.0, 6.0])
    write_run(
        tmp_path / "a", "s0", [], seed=0, metrics=m, snapshots=SNAPS, eval=ahc_like_eval(0, GATE_ON_POWER[0])
    )
    zipped = write_run(
        tmp_path / "b", "s0", [], seed=0, metrics=m, snapshots=SNAPS, eval=ahc_like_eval(0, GATE_ON_POWER[0])
    )
    for f in [zipped / "metrics.csv", *(zipped / "eval").glob("*.csv")]:
        f.with_name(f.name + ".gz").write_bytes(gzip.compress(f.read_bytes()))
        f.unlink()
    a = build_report(tmp_path / "a", settings, defaults=defaults)
    b = build_report(tmp_path / "b", settings, defaults=defaults)
    assert not b.issues
    for name in ("summary", "training", "max_speed_vs_payload", "energy"):
        pd.testing.assert_frame_equal(csv(a, name), csv(b, name))


def test_table1_shares_and_stage_starts_from_snapshots(tmp_path, settings, defaults):
    """payload_stages.csv: each stage's first iteration and the envs' payload shares in its
    ranges, from the snapshots' 1 kg histograms, beside the configured shares."""
    stages = [
        {"ranges": [[0.0, 4.0]], "weights": [1.0]},
        {"ranges": [[0.0, 4.0], [4.0, 8.0]], "weights": [0.25, 0.75]},
    ]
    m = {"iteration": [1, 2, 3, 4], "env_steps": [48, 96, 144, 192], "episode_return": [1.0, 2.0, 3.0, 4.0],
         "active_area": [4.0, 4.0, 6.0, 6.0], "payload_stage": [1, 1, 2, 2]}  # fmt: skip
    run = write_run(tmp_path, "s0", [], seed=0, iterations=4, metrics=m,
                    snapshots=[(1, [0, 10, 0], 1), (2, [0, 15, 5], 1), (3, [2, 20, 10], 2), (4, [2, 25, 12], 2)])  # fmt: skip
    cfg = yaml.safe_load((run / ".hydra" / "config.yaml").read_text())
    cfg["payload"] = {"name": "staged", "stages": stages}
    (run / ".hydra" / "config.yaml").write_text(yaml.safe_dump(cfg))
    hists = {1: [5, 5, 5, 5], 2: [5, 5, 5, 5], 3: [1, 1, 1, 1, 3, 3, 3, 3], 4: [1, 0, 1, 0, 2, 2, 2, 0, 0]}
    for it, h in hists.items():
        f = run / "curriculum" / f"iter_{it:06d}.pt"
        snap = torch.load(f, weights_only=True)
        snap["payload_kg_hist"] = torch.tensor(h, dtype=torch.float32)
        torch.save(snap, f)
    rep = build_report(tmp_path, settings, defaults=defaults)
    t = csv(rep, "payload_stages").set_index(["stage", "range_kg"])
    assert t.loc[(1, "0-4"), "share_mean"] == 1.0 and t.loc[(1, "0-4"), "first_iteration_mean"] == 1
    assert t.loc[(2, "0-4"), "first_iteration_mean"] == 3 and t.loc[(2, "4-8"), "table1_share"] == 0.75
    # Stage 2's snapshots together: 4 + 2 = 6 of 16 + 8 = 24 envs below 4 kg.
    assert abs(t.loc[(2, "0-4"), "share_mean"] - 6 / 24) < 1e-9
    assert abs(t.loc[(2, "4-8"), "share_mean"] - 18 / 24) < 1e-9
    assert "## Table I" in (rep.out / "report.md").read_text()

    # Episodes of one iteration (0.48 s of 0.02 s steps, 24 per iteration): stage 2's snapshot at
    # its first iteration still holds stage 1's masses and is left out; the one after it counts.
    cfg.update(env={"episode_length_s": 0.48}, sim={"dt": 0.005, "decimation": 4}, algo={"num_steps": 24})
    (run / ".hydra" / "config.yaml").write_text(yaml.safe_dump(cfg))
    f = run / "curriculum" / "iter_000004.pt"
    snap = torch.load(f, weights_only=True)
    snap["payload_kg_hist"] = torch.tensor([0, 0, 1, 0, 3, 3, 3, 0], dtype=torch.float32)
    torch.save(snap, f)
    t = csv(build_report(tmp_path, settings, defaults=defaults), "payload_stages").set_index(
        ["stage", "range_kg"]
    )
    assert t.loc[(2, "0-4"), "first_iteration_mean"] == 3
    assert abs(t.loc[(2, "0-4"), "share_mean"] - 1 / 10) < 1e-9  # both snapshots: 5 / 26
    assert abs(t.loc[(2, "4-8"), "share_mean"] - 9 / 10) < 1e-9


def test_paired_comparison_by_hand():
    """ "AHC faster at every payload" / "AHC w/o close to WTW": compared only where both ran
    without failing, the mean of a − b (or of a / b − 1 in %)."""
    from ahc.report.aggregate import paired

    t = pd.DataFrame(
        {
            "variant": ["A"] * 4 + ["B"] * 3,
            "payload_kg": [0, 5, 10, 15, 0, 5, 10],
            "v": [3.0, 2.0, 1.0, 0.5, 2.0, 2.5, 9.0],
            "failed": [False, False, False, False, False, False, True],
        }
    )
    p = paired(t, "A", "B", "v", ["payload_kg"])
    assert (p.n_conditions, p.n_a_higher) == (2, 1) and p.mean_difference == pytest.approx(0.25)
    r = paired(t, "A", "B", "v", ["payload_kg"], relative=True)
    assert r.mean_difference == pytest.approx(((3 / 2 - 1) + (2 / 2.5 - 1)) / 2 * 100)
    assert paired(t, "A", "C", "v", ["payload_kg"]) is None


def test_headline_rows_compare_ahc_with_wtw(study):
    md = (study.out / "report.md").read_text()
    # Max speed: only 0 kg was carried by both (AHC 2.3, WTW 1.3 m/s).
    assert (
        "| max speed (Fig 5), AHC vs WTW | AHC faster at every payload | AHC faster at 1 of 1 payloads" in md
    )
    assert "by +1.00 m/s on average" in md
    # AHC w/o and WTW drew the same power at each of the four 1 and 2 m/s conditions.
    assert (
        "| average power, AHC w/o vs WTW (Fig 6) | close (the saving comes from the gate) | +0.0 % over 4"
        in md
    )
    assert "| final command area (Fig 7), AHC vs WTW | AHC larger | 7.0 ± 1.4 vs 4.0 ± 0.0 m/s·rad/s |" in md


def test_headline_says_when_no_payload_was_carried_by_both(tmp_path, settings, defaults):
    fails = {"max_speed.csv": max_speed({0: ([0.0, 0.0], [1, 1])})}
    m = metrics([1.0, 1.0, 1.0], [1.0, 1.0, 1.0])
    write_run(tmp_path, "ahc_s0", [], seed=0, metrics=m, eval=fails)
    write_run(tmp_path, "wtw_s0", ["variant=wtw"], seed=0, curriculum="grid", metrics=m, eval=fails)
    md = (build_report(tmp_path, settings, defaults=defaults).out / "report.md").read_text()
    assert (
        "| max speed (Fig 5), AHC vs WTW | AHC faster at every payload | – (no payload that both carried) |"
        in md
    )


def test_headline_marks_the_real_robot_condition_failed_not_unevaluated(tmp_path, settings, defaults):
    """The paper's 3 m/s, 12 kg condition evaluated and failed (every trial fell) is ×, not "not
    evaluated" with advice to add what the protocol already had."""
    m = metrics([1.0, 1.0, 1.0], [1.0, 1.0, 1.0])
    fell = {"tracking.csv": per_cell({(3, 12): [(float("nan"), 1)] * 4, (1, 0): [(0.1, 0)] * 4}, ["rmse"])}
    write_run(tmp_path, "ahc_s0", [], seed=0, metrics=m, eval=fell)
    md = (build_report(tmp_path, settings, defaults=defaults).out / "report.md").read_text()
    row = next(ln for ln in md.splitlines() if ln.startswith("| AHC at 3 m/s command, 12 kg"))
    assert row.endswith("| × (100% of the tracking trials failed) |"), row


def test_recomposed_choices_follow_what_the_run_saved(defaults):
    # A run without .hydra/hydra.yaml, trained as variant=wtw when that preset still had staged
    # payloads: today's conf/ would recompose payload=fixed and call it the paper's WTW.
    from omegaconf import OmegaConf

    from ahc.report.discovery import Run
    from ahc.report.variants import Namer, compose_choices

    namer = Namer(defaults, compose_choices([]), ())
    saved = {"seed": 0, "curriculum": {"name": "grid"}, "payload": {"name": "staged"}}
    old = Run(pathlib.Path("old"), "old", config=OmegaConf.create(saved), overrides=["variant=wtw"])
    choices = namer.choices(old)
    assert (choices["curriculum"], choices["gate"], choices["payload"]) == ("grid", "off", "staged")
    # Without a saved name, today's composition stands.
    bare = Run(pathlib.Path("new"), "new", config=OmegaConf.create({"seed": 1}), overrides=["variant=wtw"])
    assert namer.choices(bare)["payload"] == "fixed"


@pytest.mark.parametrize("group", SELF_NAMED_GROUPS)
def test_self_named_options_save_their_own_name(group):
    # The rule above holds only if every option's `name` is its option name. Options are YAML
    # files or dataclasses in Hydra's ConfigStore (ahc/curriculum/config.py registers both groups).
    from hydra.core.config_store import ConfigStore

    import ahc.curriculum.config  # noqa: F401

    files = {p.stem for p in pathlib.Path(__file__).parents[1].glob(f"conf/{group}/*.yaml")}
    stored = {name.removesuffix(".yaml") for name in ConfigStore.instance().repo.get(group, {})}
    options = sorted(files | stored)
    assert len(options) >= 2, options
    for option in options:
        assert compose([f"{group}={option}"], check=False)[group].name == option


def test_a_reward_only_arm_splits_the_saving_into_the_rewards_and_the_tests(tmp_path, settings, defaults):
    """With AHC reward-only beside AHC and AHC w/o, the report gives the reward term's share
    (reward-only vs w/o) and the energy test's (AHC vs reward-only); without it, neither."""
    make_study(tmp_path)
    plain = build_report(tmp_path, settings, defaults=defaults)
    assert "power_vs_reward_only_pct" not in csv(plain, "energy") and not plain.test_savings
    assert "energy test alone" not in (plain.out / "report.md").read_text()
    # Reward-only draws 90 % of AHC w/o's power: AHC's 80 % is then 8/9 of reward-only's.
    for seed in (0, 1):
        power = {k: 0.9 * w for k, w in GATE_OFF_POWER[seed].items()}
        r = [1.0, 2.0, 3.0]
        write_run(
            tmp_path, f"ro_s{seed}", ["variant=ahc_reward_only"], seed=seed,
            metrics=metrics(r, [4.0, 4.0, 6.0]), snapshots=SNAPS, eval=ahc_like_eval(seed, power),
        )  # fmt: skip
    rep = build_report(tmp_path, settings, defaults=defaults)
    assert [v.name for v in rep.variants] == ["AHC", "AHC reward-only", "AHC w/o", "WTW"]
    t = csv(rep, "energy").set_index(["variant", "vx_cmd", "payload_kg"])
    assert t.loc[("AHC reward-only", 1, 0), "power_vs_gate_off_pct"] == pytest.approx(-10.0)
    assert t.loc[("AHC", 1, 0), "power_vs_reward_only_pct"] == pytest.approx((80 / 90 - 1) * 100)
    assert t.loc["AHC w/o", "power_vs_reward_only_pct"].isna().all()
    assert {(s.variant, s.baseline) for s in rep.savings} == {
        ("AHC", "AHC w/o"),
        ("AHC reward-only", "AHC w/o"),
    }
    (test,) = rep.test_savings
    assert (test.variant, test.baseline, test.n_conditions) == ("AHC", "AHC reward-only", 4)
    text = (rep.out / "report.md").read_text()
    assert "AHC reward-only vs AHC w/o: -10.0 % power on average" in text
    assert "AHC vs AHC reward-only (the energy test alone, the same reward)" in text


def test_the_runs_table_says_where_each_run_ran_and_from_which_code(tmp_path, settings, defaults):
    """machine.txt as study.sh leaves it over three calls (nvidia-smi's header, the GPU, the commit;
    a comment and du's line of Warp's cache among them): each GPU and commit once, in call order."""
    m = metrics([1.0, 2.0, 3.0], [4.0, 4.0, 6.0])
    run = write_run(tmp_path, "ahc_s0", [], seed=0, metrics=m, snapshots=SNAPS)
    header = "name, memory.total [MiB], driver_version"
    (run / "machine.txt").write_text(
        "# trained in three calls\n"
        f"{header}\nNVIDIA H100 80GB HBM3, 81559 MiB, 580.178.04\ncommit e84956a2a4de95aca3ae\n"
        f"{header}\nNVIDIA H100 80GB HBM3, 81559 MiB, 580.178.04\ncommit 1721b0111b06bdaecd73\n21M\t/root/.cache/warp\n"
        f"{header}\nNVIDIA H200, 143771 MiB, 580.178.04\ncommit 1721b0111b06bdaecd73\n"
    )  # fmt: skip
    write_run(tmp_path, "ahc_s1", [], seed=1, metrics=m, snapshots=SNAPS)  # a CPU run: none
    text = (build_report(tmp_path, settings, defaults=defaults).out / "report.md").read_text()
    assert "| ahc_s0 | AHC | NVIDIA H100 80GB HBM3, NVIDIA H200 | e84956a, 1721b01 |" in text, text
    assert "| ahc_s1 | AHC | – | – |" in text


def test_fig5_ends_a_few_kg_past_the_heaviest_payload_carried():
    """An evaluation to 60 kg of policies that fail at ~20 kg: Fig 5 shows up to 5 kg past the
    heaviest payload any variant carried; a grid that ends near it is shown whole."""
    from ahc.report.figures import _shown_end

    def table(carried_to: float, grid_to: int) -> pd.DataFrame:
        kg = np.arange(0, grid_to + 1, dtype=float)
        return pd.DataFrame({"variant": "AHC", "payload_kg": kg, "failed": kg > carried_to})

    assert _shown_end(table(18, 60)) == 23.0
    assert _shown_end(table(18, 22)) is None
    assert _shown_end(table(-1, 60)) is None  # nothing carried: the whole grid, all ×
