"""A run folder belongs to one run: one writer at a time (a real second process against a held
lock), names that never collide."""

import os
import pathlib
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from cli_helpers import only_run, rows
from cli_helpers import run_ahc as ahc
from test_train_cli import TINY

from ahc.rundir import LOCK, RunInUse, RunLock


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """An uninterrupted 4-iteration run (checkpoints at 2 and 4), the reference of every resume."""
    root = tmp_path_factory.mktemp("straight")
    ahc("train", *TINY, "train.iterations=4", f"run_root={root}", cwd=root)
    return only_run(root)


def snapshot(folder: pathlib.Path) -> dict:
    """Every file under ``folder`` with its bytes (what a refused command must leave as it was)."""
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def one_error_line(proc, *fragments) -> str:
    err = proc.stderr.strip()
    assert proc.returncode == 2, (proc.returncode, proc.stdout, err)
    assert err.startswith("error: ") and "\n" not in err and "Traceback" not in err, err
    assert all(f in err for f in fragments), err
    return err


# ----------------------------------------------------------------------------- one writer


HOLDER = textwrap.dedent(
    """
    import sys, time
    from ahc.rundir import RunLock
    RunLock.acquire(sys.argv[1], sys.argv[2])
    print("held", flush=True)
    time.sleep(600)
    """
)


def hold(folder: pathlib.Path, command: str = "ahc eval") -> subprocess.Popen:
    """A second process that holds ``folder``'s lock until killed."""
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(folder), command], stdout=subprocess.PIPE, text=True
    )  # fmt: skip
    assert proc.stdout.readline().strip() == "held"
    return proc


def stop(proc: subprocess.Popen) -> None:
    proc.kill()
    proc.wait(timeout=60)


def test_a_running_training_owns_its_folder(straight, tmp_path):
    """While `ahc train` runs, a second `train resume=`, an `eval` and a fresh `train` into its
    folder are refused with one line naming the trainer's PID, and change nothing."""
    run = tmp_path / "run"
    shutil.copytree(straight, run)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    trainer = subprocess.Popen(
        [sys.executable, "-m", "ahc.cli", "train", f"resume={run}", "train.iterations=400"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        deadline = time.time() + 300
        while len((run / "metrics.csv").read_text().splitlines()) < 6:  # header + 4 + one new row
            assert trainer.poll() is None and time.time() < deadline, trainer.communicate()[0]
            time.sleep(0.1)
        hydra = snapshot(run / ".hydra")
        again = ahc("train", f"resume={run}", "train.iterations=500", cwd=tmp_path, check=False)
        one_error_line(again, str(run), "in use by ahc train (resume)", f"PID {trainer.pid}")
        evaluated = ahc("eval", str(run), cwd=tmp_path, check=False)
        one_error_line(evaluated, "in use by ahc train (resume)", f"PID {trainer.pid}")
        fresh = ahc("train", *TINY, f"hydra.run.dir={run}", cwd=tmp_path, check=False)
        one_error_line(fresh, "holds a run already", f"resume={run}")
        assert snapshot(run / ".hydra") == hydra, ".hydra/ rewritten by a refused command"
        assert not (run / "eval").exists()
    finally:
        trainer.send_signal(signal.SIGINT)
        out, _ = trainer.communicate(timeout=300)
    assert trainer.returncode == 128 + signal.SIGINT, out
    iterations = [int(r["iteration"]) for r in rows(run)]
    assert iterations == list(range(1, len(iterations) + 1)), "one writer: one header, each row once"
    assert not (run / LOCK).exists(), "the lock file goes with the lock"


@pytest.mark.parametrize(
    "command",
    [
        ["train", "resume={run}"],
        ["eval", "{run}"],
        ["export", "{run}"],
    ],
)
def test_a_held_lock_refuses_every_writer(straight, tmp_path, command):
    run = tmp_path / "run"
    shutil.copytree(straight, run)
    holder = hold(run, "ahc eval")
    try:
        before = snapshot(run)
        args = [a.format(run=run) for a in command]
        proc = ahc(*args, cwd=tmp_path, check=False)
        one_error_line(proc, "in use by ahc eval", f"PID {holder.pid}")
        assert snapshot(run) == before
    finally:
        stop(holder)
    # kill -9 of the holder frees the folder at once (its lock file is taken over).
    with RunLock.acquire(run, "test"):
        assert (run / LOCK).read_text().split() == [str(os.getpid()), "test"]
    assert not (run / LOCK).exists()


def test_a_new_run_into_a_held_or_used_folder_is_refused(straight, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    holder = hold(empty, "ahc train")
    try:
        proc = ahc("train", *TINY, "train.iterations=1", f"hydra.run.dir={empty}", cwd=tmp_path, check=False)
        one_error_line(proc, "in use by ahc train", f"PID {holder.pid}")
        assert [p.name for p in empty.iterdir()] == [LOCK], "nothing but the holder's lock"
    finally:
        stop(holder)
    # A finished run: refused before anything is cut (its rows, its checkpoints stay).
    run = tmp_path / "finished"
    shutil.copytree(straight, run)
    before = snapshot(run)
    proc = ahc("train", *TINY, "train.iterations=2", f"hydra.run.dir={run}", cwd=tmp_path, check=False)
    one_error_line(proc, "holds a run already", f"ahc train resume={run}")
    assert snapshot(run) == before


def test_generated_folder_names_never_collide(tmp_path):
    # Two runs whose template gives one name: the second gets a suffix.
    for _ in range(2):
        ahc("train", *TINY, "train.iterations=1", "hydra.run.dir=${run_root}/same", f"run_root={tmp_path}",
            cwd=tmp_path)  # fmt: skip
    assert sorted(p.name for p in tmp_path.iterdir()) == ["same", "same_2"]
    assert all(len(rows(tmp_path / n)) == 1 for n in ("same", "same_2"))
    # Four processes claiming one name at the same moment get four folders.
    code = textwrap.dedent(
        """
        import sys, time
        from ahc.rundir import claim_new_folder
        time.sleep(max(0.0, float(sys.argv[2]) - time.time()))
        folder, lock = claim_new_folder(sys.argv[1], "ahc train", suffix=True)
        print(folder.name, flush=True)
        time.sleep(1.0)
        """
    )
    start = time.time() + 8.0  # after every process has imported torch
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code, str(tmp_path / "race" / "run"), str(start)],
            stdout=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        for _ in range(4)
    ]
    names = sorted(p.communicate(timeout=120)[0].strip() for p in procs)
    assert names == ["run", "run_2", "run_3", "run_4"], names


def test_sweep_jobs_named_alike_or_an_old_sweep_folder_are_refused(straight, tmp_path):
    proc = ahc("train", "-m", "seed=0,1", "hydra.sweep.subdir=same", f"hydra.sweep.dir={tmp_path / 's'}",
               *TINY, "train.iterations=1", cwd=tmp_path, check=False)  # fmt: skip
    one_error_line(proc, "jobs 0 and 1 would both train into same/")
    assert not (tmp_path / "s").exists()
    old = tmp_path / "old"
    shutil.copytree(straight, old / "0")
    before = snapshot(old)
    proc = ahc("train", "-m", "seed=0,1", f"hydra.sweep.dir={old}", "hydra.sweep.subdir=${hydra.job.num}",
               *TINY, "train.iterations=1", cwd=tmp_path, check=False)  # fmt: skip
    one_error_line(proc, "holds a run already", "choose another hydra.sweep.dir")
    assert snapshot(old) == before


def test_ranks_refused_by_a_held_folder_exit_together(tmp_path):
    """Under torchrun rank 0 claims the folder and tells the others: a refusal stops every rank
    (none waits in a collective for a rank that left)."""
    from test_distributed import ENV

    folder = tmp_path / "run"
    folder.mkdir()
    holder = hold(folder, "ahc train")
    try:
        cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
               "-m", "ahc.cli", "train", *TINY, "train.iterations=1", f"hydra.run.dir={folder}"]  # fmt: skip
        proc = subprocess.run(cmd, cwd=tmp_path, env={**os.environ, **ENV}, capture_output=True, text=True,
                              timeout=300)  # fmt: skip
    finally:
        stop(holder)
    assert proc.returncode != 0
    assert proc.stderr.count(f"in use by ahc train, PID {holder.pid}") >= 2, "every rank says why"
    assert [p.name for p in folder.iterdir()] == [LOCK]


def test_a_forked_child_does_not_keep_the_folder(tmp_path):
    """A child forked from the holder (a helper process of a library) that outlives it, killed,
    holds nothing: the folder is free."""
    code = textwrap.dedent(
        """
        import os, sys, time
        from ahc.rundir import RunLock
        RunLock.acquire(sys.argv[1], "ahc train")
        child = os.fork()
        if child == 0:
            time.sleep(60)
            os._exit(0)
        print(child, flush=True)
        time.sleep(60)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    child = int(proc.stdout.readline())
    try:
        with pytest.raises(RunInUse):
            RunLock.acquire(tmp_path, "test")
        proc.kill()
        proc.wait(timeout=60)
        with RunLock.acquire(tmp_path, "test"):  # the child lives on, without the lock
            os.kill(child, 0)
    finally:
        os.kill(child, signal.SIGKILL)


def test_the_lock_is_reentrant_in_one_process(tmp_path):
    outer = RunLock.acquire(tmp_path, "ahc train")
    with RunLock.acquire(tmp_path, "ahc eval"):
        pass
    assert (tmp_path / LOCK).is_file(), "the outer holder keeps it"
    outer.release()
    assert not (tmp_path / LOCK).exists()
