"""`ahc ablate`: how overrides become variants × seeds, bad input, a tiny sweep end to end, a failing job."""

import datetime

import pandas as pd
import pytest
from cli_helpers import TINY as BASE
from cli_helpers import run_ahc

from ahc.ablate import plan
from ahc.cli import main
from ahc.errors import ConfigError

TINY = [
    *BASE,
    "env.history=2",
    "train.iterations=2",
]
# Every protocol, one trial, a fraction of a second each (the eval group, ahc.eval.config).
TINY_EVAL = [
    "eval.trials=1",
    "eval.max_speed.payloads_kg=[0,10]",
    "eval.max_speed.vx_stop=1.0",
    "eval.max_speed.ramp_rate=2.0",
    "eval.max_speed.hold_s=0.5",
    "eval.max_speed.window_s=0.2",
    "eval.tracking.vx_cmd=[1.0]",
    "eval.tracking.payloads_kg=[0]",
    "eval.tracking.settle_s=0.2",
    "eval.tracking.measure_s=0.3",
    "eval.energy.payloads_kg=[0]",
    "eval.energy.settle_s=0.2",
    "eval.energy.measure_s=0.3",
    "eval.max_payload.payloads_kg=[13]",
    "eval.max_payload.settle_s=0.2",
    "eval.max_payload.course_s=0.6",
]
EVAL_FILES = ("max_speed.csv", "tracking.csv", "energy.csv", "max_payload.csv", "eval.json")
REPORT_FILES = (
    "table2_max_payload.csv",
    "max_speed_vs_payload.csv",
    "tracking_rmse.csv",
    "energy.csv",
    "training.csv",
    "fig3_velocity_sampling.png",
    "fig5_agility.png",
    "fig6_energy.png",
    "fig7_training.png",
    "report.md",
)


def test_one_override_is_the_default_plus_that_variant(tmp_path):
    p = plan(["gate=off", "env.num_envs=6", f"run_root={tmp_path}"])
    assert p.axes == [("gate", ["on", "off"])]
    assert p.variants == [["gate=on"], ["gate=off"]]
    assert p.seeds == [0, 1, 2], "conf/ablate/default.yaml"
    assert "env.num_envs=6" in p.fixed and any(o.startswith("experiment=") for o in p.fixed)
    assert p.sweep_dir.parent == tmp_path and p.sweep_dir.name.startswith("ablate_")


def test_swept_overrides_are_a_cross_product_with_the_default(tmp_path):
    p = plan(["curriculum=grid,elo", "gate=on,off", f"run_root={tmp_path}"])
    assert p.axes == [("curriculum", ["elo", "grid"]), ("gate", ["on", "off"])]
    assert len(p.variants) == 4 and ["curriculum=elo", "gate=on"] in p.variants
    assert "seed=0,1,2" in p.argv() and "curriculum=elo,grid" in p.argv()


def test_paper_study_and_plain_keys(tmp_path):
    p = plan(["paper", "ablate.seeds=[4,5]", f"run_root={tmp_path}"])
    assert p.axes == [("variant", ["ahc", "ahc_wo_gate", "wtw"])] and p.seeds == [4, 5]
    p = plan(["curriculum.k=16", f"run_root={tmp_path}"])
    assert p.axes == [("curriculum.k", ["auto", "16"])], "a plain key's default value joins it"
    p = plan(["curriculum.k=auto", f"run_root={tmp_path}"])
    assert p.axes == [("curriculum.k", ["auto"])], "the default itself: one variant, not two"
    p = plan(["experiment=study", "curriculum.k=16", f"run_root={tmp_path}"])
    assert p.axes == [("curriculum.k", ["64.0", "16"])], "the study's pinned K joins its axis"
    p = plan(["gate_split", f"run_root={tmp_path}"])
    assert p.axes == [("variant", ["ahc", "ahc_reward_only", "ahc_wo_gate", "wtw"])]
    p = plan(["hydra/launcher=joblib", "hydra.launcher.n_jobs=2", f"run_root={tmp_path}"])
    assert p.axes == [] and p.variants == [[]]
    assert "hydra/launcher=joblib" in p.hydra and "hydra/launcher=joblib" not in p.fixed


def test_an_existing_sweep_folder_is_not_reused(tmp_path):
    now = datetime.datetime(2026, 1, 2, 3, 4, 5)
    first = plan([f"run_root={tmp_path}"], now=now)
    first.sweep_dir.mkdir(parents=True)
    (first.sweep_dir / "0_seed=0").mkdir()
    with pytest.raises(ConfigError, match="already holds files"):
        plan([f"run_root={tmp_path}"], now=now)


@pytest.mark.parametrize(
    "args, message",
    [
        (["curriculum=nope"], "curriculum/nope"),
        (["gate=on,nope"], "gate/nope"),
        (["seed=3"], "ablate.seeds"),
        (["env.num_envs=6,8"], "setting every job shares"),
        (["papr"], "not a study"),
        (["hydra/launcher=nope"], "hydra/launcher/nope"),
        (["ablate.seeds=[0,0]"], "ablate.seeds"),
        (["ablate.seeds=[0,-1]"], "ablate.seeds=[0, -1]: expected a non-empty list of distinct"),
        (["ablate.studies.paper=[ahc,nope]", "paper"], "ablate.studies.paper: unknown variant 'nope'"),
        (["+ablate.studies.mine=[]", "mine"], "ablate.studies.mine=[]: expected a non-empty list"),
        (["ablate.evaluate=maybe"], "ablate.evaluate='maybe': must be true or false"),
        (["ablate.dir="], "ablate.dir='': expected a folder or null"),
        (["+nosuch=1"], "no default to compare with"),
        (["curriculum.alpha=-1"], "curriculum.alpha"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_launches_nothing(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exc:
        main(["ablate", *args, f"run_root={tmp_path}"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1 and message in err, err
    assert list(tmp_path.iterdir()) == [], "no sweep folder for bad input"


def jobs(root):
    (sweep,) = [d for d in root.iterdir() if d.is_dir()]
    return sweep, sorted(d for d in sweep.iterdir() if (d / ".hydra").is_dir())


def test_two_variants_two_seeds_train_evaluate_and_report(tmp_path):
    proc = run_ahc(
        # Two-iteration policies stand: compare their power anyway (the pipeline is what is tested).
        "ablate", "gate=off", *TINY, *TINY_EVAL, "ablate.seeds=[0,1]", "report.tracked_fraction=0",
        f"run_root={tmp_path}", cwd=tmp_path,
        check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    sweep, done = jobs(tmp_path)
    assert [d.name for d in done] == [
        "0_gate=on,seed=0",
        "1_gate=on,seed=1",
        "2_gate=off,seed=0",
        "3_gate=off,seed=1",
    ]
    for d in done:
        assert not (d / "FAILED").exists()
        assert len(pd.read_csv(d / "metrics.csv")) == 2
        assert all((d / "eval" / f).is_file() for f in EVAL_FILES), d
    for f in REPORT_FILES:
        assert (sweep / "report" / f).stat().st_size > 0, f
    summary = pd.read_csv(sweep / "report" / "summary.csv")
    assert summary.variant.tolist() == ["AHC", "AHC w/o"] and summary.n_runs.tolist() == [2, 2]
    assert summary.evaluated_runs.tolist() == [2, 2]
    energy = pd.read_csv(sweep / "report" / "energy.csv")
    assert energy.loc[energy.variant == "AHC", "power_vs_gate_off_pct"].notna().all()
    assert "AHC w/o" in proc.stdout and "job(s) failed" not in proc.stdout


def test_a_failing_job_does_not_stop_the_sweep(tmp_path, monkeypatch, capsys):
    from ahc.training import Trainer

    train = Trainer.train

    def flaky(self, *a, **k):
        if self.cfg.curriculum.name == "grid":
            raise RuntimeError("injected failure\nsecond line")
        return train(self, *a, **k)

    monkeypatch.setattr(Trainer, "train", flaky)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(["ablate", "paper", *TINY, "ablate.seeds=[0]", "ablate.evaluate=false", f"run_root={tmp_path}"])
    assert exc.value.code == 1
    sweep, done = jobs(tmp_path)
    assert [d.name for d in done] == [
        "0_seed=0,variant=ahc",
        "1_seed=0,variant=ahc_wo_gate",
        "2_seed=0,variant=wtw",
    ]
    assert (done[2] / "FAILED").read_text().splitlines()[0] == "RuntimeError: injected failure second line"
    for d in done[:2]:
        assert not (d / "FAILED").exists() and len(pd.read_csv(d / "metrics.csv")) == 2
    out = capsys.readouterr().out
    assert "1 job(s) failed" in out and "2_seed=0,variant=wtw: RuntimeError: injected failure" in out
    md = (sweep / "report" / "report.md").read_text()
    assert "2_seed=0,variant=wtw" in md and "job failed: RuntimeError: injected failure" in md
    assert pd.read_csv(sweep / "report" / "summary.csv").variant.tolist() == ["AHC", "AHC w/o"]


def test_cfg_job_prints_the_first_job_and_runs_nothing(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["ablate", "gate=off", "--cfg", "job", f"run_root={tmp_path}"])
    assert exc.value.code in (0, None)
    out = capsys.readouterr().out
    assert "in_success: true" in out and "ablate:" in out
    assert list(tmp_path.iterdir()) == []
