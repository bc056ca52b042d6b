"""Bad input, every command: one `error:` line naming the problem and what is valid, exit code 2,
no traceback, nothing written (no stub run folder), and checked before any work starts."""

import os
import pathlib
import shutil
import subprocess

import pytest
import torch
from cli_helpers import TINY, one_line_error, readonly_command
from cli_helpers import run_ahc as ahc

from ahc.rundir import remove_stub


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> pathlib.Path:
    """A 1-iteration run folder (read-only uses take a copy)."""
    root = tmp_path_factory.mktemp("trained")
    ahc("train", *TINY, "env.history=2", "train.iterations=1", f"run_root={root}", cwd=root)
    (run,) = [p for p in root.iterdir() if p.is_dir()]
    return run


def nothing_written(root: pathlib.Path) -> None:
    assert list(root.iterdir()) == [], f"a rejected command left {list(root.iterdir())}"


@pytest.mark.parametrize(
    "override, fragments",
    [
        ("seed=abc", ["seed='abc'", "integer"]),
        ("seed=-1", ["seed=-1", "integer from 0"]),
        ("seed=1.5", ["seed=1.5", "integer"]),
        ("+train.foo=1", ["train.foo", "nothing would read it", "iterations"]),
        ("+train.iteration=3", ["train.iteration", "did you mean train.iterations?"]),
        ("++nosuch.key=1", ["nosuch", "top-level keys"]),
        ("sim.threadz=1", ["sim.threadz", "did you mean sim.threads?"]),
        ("env.rewards.scales.base_acc=-1", ["env.rewards.scales.base_acc", "+env.rewards.scales.base_acc="]),
        ("actuator=dc_motor actuator.kp=abc", ["actuator.kp='abc'", "expected a number"]),
        ("payload=fixed payload.range=[0,500]", ["payload.range", "500 kg", "robot.payload.max_mass=30"]),
        ("eval.video.payload_kg=95", ["eval.video.payload_kg", "95 kg", "eval.payload_limit_kg=80"]),
        ("run_root=", ["run_root=''", "expected a folder"]),
        # The groups declared as dataclasses: a value out of range, at its full key.
        ("logger=wandb logger.mode=x", ["logger.mode='x'", "online, offline"]),
        ("report.dpi=5000", ["report.dpi=5000", "at most 1200"]),
        ("robot.pd.kp=-1", ["robot.pd.kp=-1", "must be > 0"]),
        ("train.keep_checkpoints=-1", ["train.keep_checkpoints=-1", "non-negative"]),
        ("success.rule=median", ["success.rule='median'", "ahc, wtw"]),
        ("commands.resolution=[0,0.5]", ["commands.resolution=[0.0, 0.5]", "must be > 0"]),
        ("ablate.studies.paper=[ahc,nope]", ["ablate.studies.paper", "unknown variant 'nope'"]),
    ],
)
def test_bad_values_and_unknown_keys(tmp_path, monkeypatch, capsys, override, fragments):
    monkeypatch.chdir(tmp_path)
    root = [] if override.startswith("run_root") else [f"run_root={tmp_path}"]
    err = one_line_error(capsys, "train", *override.split(), *root)
    assert all(f in err for f in fragments), err
    nothing_written(tmp_path)


def test_keys_the_config_opens_to_names_are_still_accepted():
    from ahc.config import compose

    cfg = compose(["+ablate.studies.mine=[ahc,wtw]", "+demo=synthetic", "++train.iterations=3"])
    assert list(cfg.ablate.studies.mine) == ["ahc", "wtw"] and cfg.train.iterations == 3


@pytest.mark.parametrize("where", ["/proc/x", "file/x"])
def test_run_root_that_cannot_be_created(tmp_path, monkeypatch, capsys, where):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file").write_text("a file, not a folder")
    err = one_line_error(capsys, "train", *TINY, f"run_root={where}")
    assert f"run_root={where}" in err and ("cannot write there" in err or "is a file" in err), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_sweep_job_folder_names_past_the_file_system_limit(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    long = [f"eval.max_speed.payloads_kg=[{','.join(['0'] * 60)}]", "seed=0,1"]
    err = one_line_error(capsys, "train", "-m", *TINY, *long, f"run_root={tmp_path}")
    assert "hydra.sweep.subdir" in err and "255" in err and "hydra.job.num" in err, err
    nothing_written(tmp_path)


def readonly_run(folder: pathlib.Path, *args, cwd):
    cmd = readonly_command(folder, *args)
    if cmd is None:
        pytest.skip("no read-only folder can be made here (root without unshare -m)")
    try:
        return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=300)
    finally:
        folder.chmod(0o755)


def assert_refused(proc, fragment):
    err = proc.stderr.strip()
    assert proc.returncode == 2 and err.startswith("error:") and "\n" not in err, (proc.returncode, err)
    assert fragment in err and "cannot write there" in err, err


def test_read_only_run_root_for_train(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    proc = readonly_run(ro, "train", *TINY, f"run_root={ro}", cwd=tmp_path)
    assert_refused(proc, f"run_root={ro}")
    nothing_written(ro)


@pytest.mark.parametrize("command", ["eval", "export"])
def test_read_only_run_for_eval_and_export_fails_before_any_work(trained, tmp_path, command):
    run = tmp_path / "run"
    shutil.copytree(trained, run)
    before = sorted(p.relative_to(run) for p in run.rglob("*"))
    proc = readonly_run(run, command, str(run), cwd=tmp_path)
    assert_refused(proc, str(run / command))
    assert "ahc eval" not in proc.stdout, "the evaluation started before the write check"
    assert sorted(p.relative_to(run) for p in run.rglob("*")) == before


def test_read_only_runs_folder_for_report(trained, tmp_path):
    runs = tmp_path / "runs"
    shutil.copytree(trained, runs / trained.name)
    proc = readonly_run(runs, "report", str(runs), cwd=tmp_path)
    assert_refused(proc, "report.out=report")
    assert not (runs / "report").exists()


def test_eval_export_and_report_on_a_file(tmp_path, capsys):
    f = tmp_path / "metrics.csv"
    f.write_text("iteration\n1\n")
    for command in ("eval", "export"):
        assert "a file, not a run folder" in one_line_error(capsys, command, str(f))
    assert "a file, not a folder of runs" in one_line_error(capsys, "report", str(f))
    assert "a file, not a run folder" in one_line_error(capsys, "train", f"resume={f}")


def test_report_on_a_folder_of_garbage(tmp_path, capsys):
    run = tmp_path / "garbage" / "run"
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "config.yaml").write_text(": not yaml {")
    (run / "metrics.csv").write_bytes(os.urandom(64))
    err = one_line_error(capsys, "report", str(tmp_path / "garbage"))
    assert "none of its 1 run(s) is readable" in err and "run:" in err, err
    assert sorted(p.name for p in (tmp_path / "garbage").iterdir()) == ["run"], "no report/ written"


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")
def test_sim_warp_without_cuda(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    tiny = [o for o in TINY if not o.startswith("sim.")]
    err = one_line_error(capsys, "train", *tiny, "sim=warp", f"run_root={tmp_path}")
    assert "sim.device=cuda: CUDA is not available" in err and "sim=mujoco" in err, err
    nothing_written(tmp_path)


def test_menagerie_robot_offline(tmp_path, monkeypatch, capsys):
    """No copy (MENAGERIE_ROOT), an empty cache and no network (a download URL nothing answers)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("MENAGERIE_ROOT", raising=False)
    monkeypatch.setenv("MENAGERIE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("MENAGERIE_BASE_URL", "http://127.0.0.1:9/")
    runs = tmp_path / "runs"
    err = one_line_error(capsys, "train", *TINY, "robot=go2_menagerie", f"run_root={runs}")
    assert "robot=go2_menagerie" in err and "MENAGERIE_ROOT" in err and "robot=go2" in err, err
    assert not runs.exists()


def test_hydra_flags_print_without_a_traceback(tmp_path):
    for flags, expect in ((["--hydra-help"], "Hydra"), (["--info"], "Defaults"), (["--cfg", "job"], "seed:")):
        proc = ahc("train", *flags, cwd=tmp_path)
        assert expect in proc.stdout and "Traceback" not in proc.stdout + proc.stderr, flags
    proc = ahc("train", "--cfg", "job", "nosuch=1", cwd=tmp_path, check=False)
    assert proc.returncode == 2 and proc.stderr.strip().startswith("error: nosuch"), proc.stderr
    nothing_written(tmp_path)


def test_corrupt_checkpoint_message_is_whole(trained, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(trained, run)
    latest = run / "checkpoints" / "iter_000001.pt"  # named: latest.pt would fall back to it
    latest.write_bytes(latest.read_bytes()[:2000])  # a torn zip archive
    err = one_line_error(capsys, "eval", str(run), "checkpoint=1")
    reason = err.split("corrupt checkpoint (", 1)[1]
    assert reason.endswith(")") and len(reason) > 20, err
    # torch's own first line, word for word (nothing cut mid-word).
    with pytest.raises(Exception) as exc:
        torch.load(latest, weights_only=False)
    assert str(exc.value).splitlines()[0].strip() in reason, (err, str(exc.value))


def test_a_failed_start_leaves_no_stub_folder(tmp_path):
    stub = tmp_path / "run"
    for name in (".hydra/config.yaml", ".hydra/overrides.yaml", "train.log"):
        (stub / name).parent.mkdir(parents=True, exist_ok=True)
        (stub / name).write_text("x")
    for d in ("checkpoints", "curriculum", "tb"):
        (stub / d).mkdir()
    remove_stub(stub)
    assert not stub.exists()
    # A folder with anything of a run, or of the user, keeps everything.
    kept = tmp_path / "kept"
    (kept / ".hydra").mkdir(parents=True)
    (kept / "notes.txt").write_text("mine")
    remove_stub(kept)
    assert (kept / "notes.txt").is_file() and (kept / ".hydra").is_dir()
