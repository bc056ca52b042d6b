"""A run folder belongs to one run: one writer at a time (a real second process against a held
lock), names that never collide, resuming after a kill during the first checkpoint write,
checkpoints that say what they must match (and are found out when damaged), and metrics.csv
made consistent with the checkpoint on resume."""

import os
import pathlib
import random
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import pytest
import torch
from cli_helpers import one_line_error, only_run, rows
from cli_helpers import run_ahc as ahc
from test_train_cli import TINY, assert_rows_match

from ahc.errors import RunDirError
from ahc.rundir import (
    LOCK,
    MetricsCSV,
    RunDir,
    RunInUse,
    RunLock,
    find_checkpoint,
    load_checkpoint,
    metrics_upto,
    read_checkpoint,
    save_checkpoint,
)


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


def at_iteration_2(straight, where: pathlib.Path) -> pathlib.Path:
    """``straight`` as a kill -9 during its first latest.pt write leaves it: iter_000002.pt whole,
    latest.pt not there (a torn temp file instead), rows 1-2, no segments.pt yet."""
    run = where / "run"
    shutil.copytree(straight, run)
    ckpts = run / "checkpoints"
    half = (ckpts / "latest.pt").read_bytes()[:5000]
    for name in ("latest.pt", "iter_000004.pt"):
        (ckpts / name).unlink()
    (ckpts / ".latest.pt.x1y2z3.tmp").write_bytes(half)
    (run / "segments.pt").unlink()
    lines = (run / "metrics.csv").read_text().splitlines(keepends=True)
    (run / "metrics.csv").write_text("".join(lines[:3]))
    return run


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
    # As a trainer leaves the folder between iter_000004.pt and latest.pt: a command that read
    # the checkpoints before the lock would say which it chose, a second line before the error.
    shutil.copy(RunDir(run).checkpoint_path(2), RunDir(run).checkpoint_path("latest"))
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


@pytest.mark.parametrize("override", ["hydra.run.dir=", "hydra.run.dir=null", "hydra.run.dir=[a,b]"])
def test_a_run_folder_that_names_none_is_one_line(tmp_path, monkeypatch, capsys, override):
    monkeypatch.chdir(tmp_path)
    err = one_line_error(capsys, "train", *TINY, override)
    assert f"{override}: expected a folder" in err, err
    assert list(tmp_path.iterdir()) == []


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


# ----------------------------------------------------------------------------- after any crash


def test_a_kill_during_the_first_latest_write_resumes_from_iter(straight, tmp_path):
    run = at_iteration_2(straight, tmp_path)
    proc = ahc("train", f"resume={run}", "train.iterations=4", cwd=tmp_path)
    said = [ln for ln in (proc.stdout + proc.stderr).splitlines() if "latest.pt: missing" in ln]
    assert len(said) == 1 and "; using iter_000002.pt (iteration 2)" in said[0], proc.stderr
    assert_rows_match(rows(run), rows(straight))
    assert load_checkpoint(RunDir(run))["iteration"] == 4
    assert not list((run / "checkpoints").glob(".*.tmp"))


def test_eval_of_latest_falls_back_to_the_newest_complete_checkpoint(straight, tmp_path):
    run = at_iteration_2(straight, tmp_path)
    proc = ahc("eval", str(run), "eval.protocols=[tracking]", "eval.trials=1", "eval.tracking.vx_cmd=[0.5]",
               "eval.tracking.payloads_kg=[0]", "eval.tracking.settle_s=0.1", "eval.tracking.measure_s=0.1",
               cwd=tmp_path)  # fmt: skip
    assert proc.stderr.count("latest.pt: missing; using iter_000002.pt") == 1, proc.stderr
    assert "(checkpoints/iter_000002.pt, iteration 2)" in proc.stdout


def test_latest_damaged_or_older_than_an_iter(straight, tmp_path, caplog):
    run = tmp_path / "run"
    shutil.copytree(straight, run)
    r = RunDir(run)
    latest = r.checkpoint_path("latest")
    flip(latest, [len(latest.read_bytes()) // 2])
    path, ckpt = find_checkpoint(r)
    assert path.name == "iter_000004.pt" and ckpt["iteration"] == 4
    assert "latest.pt: damaged checkpoint (its bytes do not match" in caplog.text
    assert "using iter_000004.pt (iteration 4)" in caplog.text
    # Killed between iter_000004.pt and latest.pt: latest at 2, iter_000004.pt newer.
    shutil.copy(r.checkpoint_path(2), latest)
    assert find_checkpoint(r)[0].name == "iter_000004.pt"
    # Nothing complete: one line that says so.
    for p in r.periodic_checkpoints():
        flip(p[1], [100])
    latest.unlink()
    with pytest.raises(RunDirError, match="no complete checkpoint: latest.pt is missing and .*damaged"):
        find_checkpoint(r)


# ----------------------------------------------------------------------------- damaged, mismatched


def flip(path: pathlib.Path, positions) -> None:
    data = bytearray(path.read_bytes())
    for i in positions:
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))


def test_every_flipped_byte_is_found(straight, tmp_path):
    source = straight / "checkpoints" / "iter_000002.pt"
    size = source.stat().st_size
    path = tmp_path / "c.pt"
    rng = random.Random(0)
    positions = [0, 1, size // 2, size - 1, size - 40, size - 76, size - 80, size - 97]
    positions += rng.sample(range(size), 150)
    for i in positions:
        shutil.copy(source, path)
        flip(path, [i])
        with pytest.raises(RunDirError, match="damaged|corrupt|not an ahc checkpoint"):
            read_checkpoint(path)
    shutil.copy(source, path)
    flip(path, rng.sample(range(size), 64))  # the fault campaign's 64 flipped bytes
    with pytest.raises(RunDirError, match="damaged|corrupt"):
        read_checkpoint(path)
    shutil.copy(source, path)
    assert read_checkpoint(path)["iteration"] == 2


def test_unsealed_checkpoints_load_by_version(tmp_path):
    old = tmp_path / "old.pt"
    torch.save({"iteration": 3, "version": 1}, old)  # written before checkpoints were sealed
    assert read_checkpoint(old)["iteration"] == 3
    new = tmp_path / "new.pt"
    torch.save({"iteration": 3, "version": 2}, new)  # a sealed kind that lost its seal
    with pytest.raises(RunDirError, match="SHA-256 it was written with is missing"):
        read_checkpoint(new)
    save_checkpoint({"iteration": 3, "version": 2}, new)
    assert read_checkpoint(new)["iteration"] == 3


def edited(straight, where: pathlib.Path, edit, *, seal: bool = True) -> pathlib.Path:
    """A copy of ``straight`` whose latest.pt (and iter_000004.pt) is ``edit``-ed."""
    run = where / "run"
    shutil.copytree(straight, run)
    for name in ("latest.pt", "iter_000004.pt"):
        path = run / "checkpoints" / name
        ckpt = torch.load(path, weights_only=False)
        edit(ckpt)
        if seal:
            save_checkpoint(ckpt, path)
        else:
            torch.save(ckpt, path)
    return run


def _other_networks(ckpt):
    ckpt["fingerprint"]["algo.networks.actor_hidden"] = [64]
    ckpt["ppo"]["model"] = {k: torch.zeros(64, *v.shape[1:]) if k.startswith("actor.net.0") else v
                            for k, v in ckpt["ppo"]["model"].items()}  # fmt: skip


def _legacy_other_envs(ckpt):
    del ckpt["fingerprint"], ckpt["config"]
    ckpt["version"] = 1
    ckpt["priv"] = torch.cat([ckpt["priv"], ckpt["priv"]])


def _no_sim(ckpt):
    del ckpt["sim"]


@pytest.mark.parametrize(
    "edit, seal, args, fragments",
    [
        (None, True, ["env.num_envs=12"], ["made with env.num_envs=6, the config has env.num_envs=12"]),
        (None, True, ["env.history=3"], ["made with env.history=2, the config has env.history=3"]),
        (None, True, ["commands.resolution=[0.25,0.5]"], ["commands.resolution=[0.5,0.5]"]),
        (_other_networks, True, [], ["actor_hidden=[64], the config has algo.networks.actor_hidden=[32]"]),
        (_legacy_other_envs, False, [], ["priv has shape [12, 5]", "want [6, 5]"]),
        (_no_sim, True, [], ["not a whole training checkpoint (no sim)"]),
    ],
)
def test_a_mismatched_checkpoint_is_one_line_before_anything_is_rewritten(
    straight, tmp_path, edit, seal, args, fragments
):
    run = edited(straight, tmp_path, edit, seal=seal) if edit else shutil.copytree(straight, tmp_path / "run")
    before = snapshot(run)
    proc = ahc("train", f"resume={run}", "train.iterations=6", *args, cwd=tmp_path, check=False)
    one_error_line(proc, *fragments)
    assert snapshot(run) == before, ".hydra/, metrics or checkpoints changed by a refused resume"


def test_eval_of_another_runs_networks_is_one_line(straight, tmp_path):
    run = edited(straight, tmp_path, _other_networks)
    proc = ahc("eval", str(run), cwd=tmp_path, check=False)
    one_error_line(
        proc, "made with algo.networks.actor_hidden=[64], the config has algo.networks.actor_hidden="
    )
    # A slim checkpoint of the walker's time (no fingerprint, no seal, no config): by its shapes.
    walker = tmp_path / "walker"
    shutil.copytree(pathlib.Path(__file__).parent / "data" / "walker", walker)
    proc = ahc("eval", str(walker), "env.history=3", cwd=tmp_path, check=False)
    one_error_line(proc, "ppo.model.obs_norm", "has shape [", "env.history=3")
    assert sorted(p.name for p in walker.iterdir()) == [".hydra", "checkpoints"]


def test_a_damaged_checkpoint_is_refused_by_resume_and_eval(straight, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(straight, run)
    for p in (run / "checkpoints").iterdir():
        flip(p, random.Random(1).sample(range(p.stat().st_size), 64))
    before = snapshot(run)
    one_error_line(ahc("train", f"resume={run}", cwd=tmp_path, check=False), "damaged checkpoint")
    one_error_line(
        ahc("eval", str(run), "checkpoint=2", cwd=tmp_path, check=False), "iter_000002.pt: damaged"
    )
    assert snapshot(run) == before


def test_a_checkpoint_from_before_the_fingerprint_resumes_exactly(straight, tmp_path):
    def legacy(ckpt):
        del ckpt["fingerprint"]
        ckpt["version"] = 1

    run = at_iteration_2(straight, tmp_path)
    path = run / "checkpoints" / "iter_000002.pt"
    ckpt = torch.load(path, weights_only=False)
    legacy(ckpt)
    torch.save(ckpt, path)  # unsealed, as version 1 wrote them
    ahc("train", f"resume={run}", "train.iterations=4", cwd=tmp_path)
    assert_rows_match(rows(run), rows(straight))
    assert "fingerprint" in load_checkpoint(RunDir(run)), "the resumed run writes today's checkpoints"


def test_a_key_newer_than_an_old_checkpoints_config_is_not_a_mismatch(straight):
    from ahc import fingerprint
    from ahc.eval.config import run_config

    cfg = run_config(RunDir(straight))
    ckpt = load_checkpoint(RunDir(straight))
    del ckpt["fingerprint"], ckpt["config"]["gate"]["log_segments"]  # a config of its time
    fingerprint.check(ckpt, cfg, path="old.pt", resume=True)
    ckpt["config"]["env"]["num_envs"] = 12  # what it does hold is still compared
    with pytest.raises(RunDirError, match="old.pt: made with env.num_envs=12, the config has env.num_envs=6"):
        fingerprint.check(ckpt, cfg, path="old.pt", resume=True)


# ----------------------------------------------------------------------------- metrics.csv


HEADER = "iteration,episode_return\n"


@pytest.mark.parametrize(
    "text, last, kept, twice",
    [
        (HEADER + "1,0.5\n2,0.75\n3,1.0\n4,1.2", 3, ["1,0.5", "2,0.75", "3,1.0"], 0),  # torn last row
        (HEADER + "1,0.5\n2,0.75\n3,1.0\n4,1.2\n5,1.3\n", 2, ["1,0.5", "2,0.75"], 0),  # rows after it
        (HEADER + "1,0.5\n2,0.75\n3,\xff\xfe garbage\n", 2, ["1,0.5", "2,0.75"], 0),  # bytes after it
        (HEADER + "1,0.5\n1,0.5\n2,0.75\n", 2, ["1,0.5", "2,0.75"], 1),  # a row written twice alike
        (HEADER + "1,0.5\n2,nan\n", 2, ["1,0.5", "2,nan"], 0),
        (HEADER, 0, [], 0),
        ("", 0, [], 0),
    ],
)
def test_metrics_are_cut_to_the_checkpoint(tmp_path, text, last, kept, twice):
    path = tmp_path / "metrics.csv"
    path.write_bytes(text.encode("latin-1"))
    header, got, n = metrics_upto(path, last)
    assert [",".join(r) for r in got] == kept and n == twice
    MetricsCSV(path, resume_from=last).write({"iteration": last + 1, "episode_return": 9.0})
    want = HEADER + "".join(f"{r}\n" for r in kept) + f"{last + 1},9.0\n"
    assert path.read_text() == want


@pytest.mark.parametrize(
    "text, fragment",
    [
        (HEADER + "1,0.5\n2,0.7", "holds iterations 1-1, but the checkpoint is at iteration 2"),
        (HEADER, "holds no rows, but the checkpoint is at iteration 2"),
        ("", "empty, but the checkpoint is at iteration 2"),
        (HEADER + "1,0.5\n2,0.7,3\n", "line 3 has 3 fields, the header 2"),
        (HEADER + "1,0.5\n2,0.x7\n", "line 3: episode_return='0.x7' is not a number"),
        (HEADER + "1,0.5\n3,0.7\n", "line 3: iteration 3 where 2 was due"),
        (HEADER + "2,0.5\n1,0.7\n", "line 2: iteration 2 where 1 was due"),
        (HEADER + "1,0.5\n" + HEADER + "1,0.6\n2,0.7\n", "line 3: iteration='iteration' is not a number"),
        (HEADER + "1,0.5\n1,0.6\n2,0.7\n", "iteration 1 a second time, with other values"),
        (HEADER + "1,\xff\n2,0.7\n", "line 2 is not UTF-8 text"),
        (HEADER + "1,0.5\n\0\0\0\0\n2,0.7\n", "line 3 holds NUL bytes"),
        ("step,episode_return\n1,0.5\n2,0.7\n", "no iteration column"),
    ],
)
def test_metrics_that_cannot_be_made_consistent_are_an_error(tmp_path, text, fragment):
    path = tmp_path / "metrics.csv"
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(RunDirError) as exc:
        MetricsCSV(path, resume_from=2)
    assert fragment in str(exc.value) and "\n" not in str(exc.value), str(exc.value)
    assert path.read_bytes() == text.encode("latin-1"), "an error leaves the file as it was"


def test_metrics_missing_only_before_the_first_iteration(tmp_path):
    path = tmp_path / "metrics.csv"
    assert metrics_upto(path, 0) == (None, [], 0)
    with pytest.raises(RunDirError, match="missing, but the checkpoint is at iteration 3"):
        metrics_upto(path, 3)


def test_resume_refuses_a_broken_metrics_row_before_anything_is_rewritten(straight, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(straight, run)
    lines = (run / "metrics.csv").read_bytes().split(b"\n")
    lines[2] = lines[2][:40] + b"\xff\xfe" + lines[2][40:]  # iteration 2, before the checkpoint's 4
    (run / "metrics.csv").write_bytes(b"\n".join(lines))
    before = snapshot(run)
    proc = ahc("train", f"resume={run}", "train.iterations=6", cwd=tmp_path, check=False)
    one_error_line(proc, "metrics.csv: line 3 is not UTF-8 text", "the checkpoint is at iteration 4")
    assert snapshot(run) == before
