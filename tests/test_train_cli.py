"""`ahc train` through the real CLI: artefacts, resume equivalence, Ctrl-C, atomic checkpoints, errors."""

import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

import pytest
import torch
from cli_helpers import TINY as BASE
from cli_helpers import only_run, rows
from cli_helpers import run_ahc as ahc

from ahc.rundir import RunDir, atomic_save, load_checkpoint

TINY = [
    *BASE,
    "env.history=2",
    "train.checkpoint_every=2",
    "train.snapshot_every=1",
    "train.log_every=1",
]
# Timing columns differ between any two runs; everything else must match on resume.
TIMING = {"steps_per_s", "collect_s", "curriculum_s", "learn_s"}


def assert_rows_match(a, b):
    assert [r["iteration"] for r in a] == [r["iteration"] for r in b]
    for ra, rb in zip(a, b, strict=True):
        for k in ra:
            if k in TIMING:
                continue
            x, y = float(ra[k]), float(rb[k])
            assert (x != x and y != y) or x == pytest.approx(y, rel=1e-5, abs=1e-6), (
                ra["iteration"],
                k,
                x,
                y,
            )


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """An uninterrupted 4-iteration run, the reference of the resume tests."""
    root = tmp_path_factory.mktemp("straight")
    ahc("train", *TINY, "train.iterations=4", f"run_root={root}", cwd=root)
    return only_run(root)


def test_train_writes_every_artefact(straight):
    run = straight
    assert (run / ".hydra" / "config.yaml").is_file() and (run / ".hydra" / "overrides.yaml").is_file()
    assert (run / "train.log").stat().st_size > 0
    r = rows(run)
    assert [int(x["iteration"]) for x in r] == [1, 2, 3, 4]
    for key in (
        "steps_per_s",
        "episode_return",
        "policy_loss",
        "approx_kl",
        "lr",
        "active_area",
        "policy_rating",
        "payload_stage",
        "mean_win_rate",
        "power",
        "vx_abs_err",
    ):
        assert key in r[0], key
    assert any(p.name.startswith("events.out.tfevents") for p in (run / "tb").iterdir())
    # Every reward term per episode, and TensorBoard's tags grouped as legged_gym / rsl_rl's.
    from omegaconf import OmegaConf
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from ahc.envs.task import VelocityTask

    # A term with a nonzero scale is logged with no more code (a term without a default is not).
    scales = VelocityTask._reward_scales(OmegaConf.load(run / ".hydra" / "config.yaml"))
    unlogged = [t for t, s in scales.items() if float(s) != 0.0 and f"rew_{t}" not in r[0]]
    assert not unlogged, f"reward terms with a scale but no rew_<term> column: {unlogged}"
    assert len(scales) > 10, sorted(scales)  # the default reward's terms, r_en included
    ea = EventAccumulator(str(run / "tb"))
    ea.Reload()
    tags = set(ea.Tags()["scalars"])
    for t in (
        "Curriculum/area",
        "Curriculum/policy_rating",
        "Curriculum/stage",
        "Perf/total_fps",
        "Loss/surrogate",
    ):
        assert t in tags, sorted(tags)
    assert not any("/" not in t for t in tags), "every tag in a group"
    assert sorted(p.name for p in (run / "curriculum").iterdir()) == [f"iter_{i:06d}.pt" for i in range(1, 5)]
    snap = torch.load(run / "curriculum" / "iter_000004.pt", weights_only=False)
    assert snap["probabilities"].shape == snap["active"].shape and "vx_counts_iteration" in snap
    ckpts = sorted(p.name for p in (run / "checkpoints").iterdir())
    assert ckpts == ["iter_000002.pt", "iter_000004.pt", "latest.pt"]
    assert load_checkpoint(RunDir(run))["iteration"] == 4


def test_resume_continues_exactly(straight, tmp_path):
    ahc("train", *TINY, "train.iterations=2", f"run_root={tmp_path}", cwd=tmp_path)
    run = only_run(tmp_path)
    ckpt = load_checkpoint(RunDir(run))
    assert ckpt["iteration"] == 2
    # The observation is rebuilt from the task's saved history, not stored a second time (a
    # third of a study checkpoint at 8192 envs).
    assert "obs" not in ckpt and "history" in ckpt["task"]
    ahc("train", f"resume={run}", "train.iterations=4", cwd=tmp_path)
    assert only_run(tmp_path) == run, "resume writes into the same folder"
    assert_rows_match(rows(run), rows(straight))


def start_training(root, *args):
    """``ahc train TINY ARGS`` in the background, output piped."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "ahc.cli", "train", *TINY, *args, f"run_root={root}"]
    return subprocess.Popen(
        cmd, cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def wait_for_rows(root, n: int, *, pattern: str = "*/metrics.csv", proc=None):
    """The run folder under ``root`` once its metrics.csv holds ``n`` rows."""
    deadline = time.time() + 300
    while time.time() < deadline:
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"ahc exited {proc.returncode} early:\n{proc.communicate()[0]}")
        for path in root.glob(pattern):
            if len(path.read_text().splitlines()) > n:
                return path.parent
        time.sleep(0.1)
    raise AssertionError(f"no run under {root} reached {n} rows")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGUSR1, signal.SIGUSR2])
def test_stop_signals_checkpoint_on_an_iteration_boundary(straight, tmp_path, sig):
    """Ctrl-C; SIGTERM (Slurm, Kubernetes, `timeout`); SIGUSR1/2 (Slurm's --signal warning)."""
    proc = start_training(tmp_path, "train.iterations=50")
    wait_for_rows(tmp_path, 1, proc=proc)
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 128 + sig, out
    assert "Traceback" not in out and f"{signal.Signals(sig).name}: stopped after iteration" in out, out
    run = only_run(tmp_path)
    stopped = load_checkpoint(RunDir(run))["iteration"]
    assert 1 <= stopped < 50 and len(rows(run)) == stopped
    if stopped < 4:
        ahc("train", f"resume={run}", "train.iterations=4", cwd=tmp_path)
    assert_rows_match(rows(run)[:4], rows(straight))


def test_a_time_limit_stops_like_a_signal_and_binds_only_its_command(straight, tmp_path):
    """train.time_limit_s: a stop on an iteration boundary with its checkpoint and exit 0, without
    a signal; a resume of the run does not take the limit from the saved overrides."""
    proc = ahc("train", *TINY, "train.iterations=100000", "train.time_limit_s=4", f"run_root={tmp_path}",
               cwd=tmp_path)  # fmt: skip
    out = proc.stdout + proc.stderr
    run = only_run(tmp_path)
    stopped = load_checkpoint(RunDir(run))["iteration"]
    assert 1 <= stopped < 100000 and len(rows(run)) == stopped, out
    assert f"train.time_limit_s=4: stopped after iteration {stopped} of 100000, checkpoint saved" in out
    assert "train.time_limit_s=4" in (run / ".hydra" / "overrides.yaml").read_text()
    ahc("train", f"resume={run}", f"train.iterations={stopped + 3}", cwd=tmp_path)  # 3 more, any time
    assert len(rows(run)) == stopped + 3
    assert_rows_match(rows(run)[:4], rows(straight))
    assert "train.time_limit_s" not in (run / ".hydra" / "overrides.yaml").read_text()


def test_a_resume_from_an_older_checkpoint_drops_what_was_logged_after_it(tmp_path):
    """A run stopped past its newest checkpoint (killed, or kept from a periodic checkpoint):
    its resume keeps only the rows and curriculum snapshots up to the checkpoint, then its own."""
    ahc("train", *TINY, "train.iterations=6", f"run_root={tmp_path}", cwd=tmp_path)
    run = RunDir(only_run(tmp_path))
    shutil.copyfile(run.checkpoint_path(4), run.checkpoint_path("latest"))  # as if 5, 6 were lost
    run.checkpoint_path(6).unlink()
    ahc("train", f"resume={run.root}", "train.iterations=5", cwd=tmp_path)
    assert [int(r["iteration"]) for r in rows(run.root)] == [1, 2, 3, 4, 5]
    assert sorted(p.name for p in run.curriculum.iterdir()) == [f"iter_{i:06d}.pt" for i in range(1, 6)]


def test_kill_9_loses_at_most_checkpoint_every_iterations(straight, tmp_path):
    """A process killed without warning (OOM killer, lost node): the run resumes from its last
    periodic checkpoint, and metrics.csv stays whole (no torn or duplicated rows)."""
    proc = start_training(tmp_path, "train.iterations=50")
    run = wait_for_rows(tmp_path, 3, proc=proc)
    proc.kill()
    proc.communicate(timeout=60)
    written = len([ln for ln in (run / "metrics.csv").read_text().splitlines()[1:] if ln])
    ckpt = load_checkpoint(RunDir(run))["iteration"]
    every = 2  # TINY's train.checkpoint_every
    assert 0 <= written - ckpt <= every, (written, ckpt)
    ahc("train", f"resume={run}", f"train.iterations={max(4, ckpt + 1)}", cwd=tmp_path)
    r = rows(run)
    assert [int(x["iteration"]) for x in r] == list(range(1, max(4, ckpt + 1) + 1))
    assert_rows_match(r[:4], rows(straight))
    assert not list(run.glob("checkpoints/.*.tmp")), "temp files of a killed write are cleaned up"


def _children(pid: int) -> list[tuple[int, str]]:
    """(pid, command line) of every descendant of ``pid`` (Linux /proc)."""
    found, parents = [], {pid}
    for _ in range(3):
        for stat in pathlib.Path("/proc").glob("[0-9]*/stat"):
            try:
                ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
                cmd = (stat.parent / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except (OSError, ValueError, IndexError):
                continue
            child = int(stat.parent.name)
            if ppid in parents and child not in parents:
                parents.add(child)
                found.append((child, cmd))
    return found


@pytest.mark.skipif(not pathlib.Path("/proc/self/stat").is_file(), reason="needs Linux /proc")
def test_submitit_requeues_a_preempted_job_and_it_resumes_from_its_folder(straight, tmp_path):
    """submitit's local launcher as a stand-in for Slurm: USR2 (its pre-emption signal) reaches the
    job, which checkpoints, is requeued by submitit and continues in the same folder."""
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    # Job folders by number: TINY's overrides would name one past a file system's 255 bytes.
    args = [
        "-m",
        "hydra/launcher=submitit_local",
        "hydra.sweep.subdir=${hydra.job.num}",
        "train.iterations=10",
    ]
    proc = start_training(tmp_path, *args, "seed=0")
    run = wait_for_rows(tmp_path, 1, pattern="sweep_*/0/metrics.csv", proc=proc)
    jobs = [pid for pid, cmd in _children(proc.pid) if "submitit.core._submit" in cmd]
    assert jobs, _children(proc.pid)
    os.kill(jobs[0], signal.SIGUSR2)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    log = (run / "train.log").read_text()
    assert "SIGUSR2: stopped after iteration" in log and "resumed" in log, log
    assert [int(r["iteration"]) for r in rows(run)] == list(range(1, 11))
    assert_rows_match(rows(run)[:4], rows(straight))


def test_interrupted_write_leaves_the_previous_checkpoint(tmp_path, monkeypatch):
    run = RunDir(tmp_path).make()
    atomic_save({"iteration": 1, "payload": "old"}, run.checkpoint_path("latest"))

    def torn_save(obj, f, *a, **k):
        f.write(b"half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", torn_save)
    with pytest.raises(OSError):
        atomic_save({"iteration": 2}, run.checkpoint_path("latest"))
    monkeypatch.undo()
    assert load_checkpoint(run)["payload"] == "old"
    assert [p.name for p in run.checkpoints.iterdir()] == ["latest.pt"], "no temp file left behind"


@pytest.mark.parametrize(
    "args, message",
    [
        (["curriculum=nope"], "curriculum/nope"),
        (["nosuch.key=1"], "nosuch.key"),
        (["env.num_envs=0"], "env.num_envs"),
        (["payload.stages.1.weights=[0.5,0.4]"], "payload.stages"),
        (["curriculum.alpha=-1"], "curriculum.alpha"),
    ],
)
def test_bad_overrides_are_one_line_and_exit_2(tmp_path, args, message):
    proc = ahc("train", *args, f"run_root={tmp_path}", cwd=tmp_path, check=False)
    assert proc.returncode == 2, proc.stderr
    err = proc.stderr.strip()
    assert err.startswith("error:") and "\n" not in err and message in err, err
    assert list(tmp_path.iterdir()) == [], "a rejected command creates no run folder"


def test_resume_errors_leave_the_folder_untouched(straight, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    proc = ahc("train", f"resume={empty}", cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "no checkpoint" in proc.stderr and "\n" not in proc.stderr.strip()
    assert list(empty.iterdir()) == []

    proc = ahc("train", f"resume={tmp_path / 'missing'}", cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "no such run folder" in proc.stderr

    # Every checkpoint corrupt (a corrupt latest.pt alone falls back to iter_000004.pt): one line,
    # exit 2, and every file of the run left as it was.
    import shutil

    run = tmp_path / "corrupt"
    shutil.copytree(straight, run)
    for path in (run / "checkpoints").iterdir():
        path.write_bytes(b"not a checkpoint")
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    proc = ahc("train", f"resume={run}", cwd=tmp_path, check=False)
    assert proc.returncode == 2 and "corrupt checkpoint" in proc.stderr and "\n" not in proc.stderr.strip()
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before
