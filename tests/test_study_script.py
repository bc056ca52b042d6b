"""benchmarks/device/study.sh on the CPU, as the study's GPU sessions use it: two runs side by
side (no MPS here, so they time-slice), one evaluated in its lane once trained, the other kept;
then on a "fresh machine" (another work folder) the kept run restored from its archive and
checkpoint parts and trained on; unpack.py gathering both calls into one run folder whose
machine.txt names the code of each call. And the script refuses to train where it cannot say
which code ran."""

import os
import pathlib
import subprocess
import sys

from bench_helpers import load_benchmark
from cli_helpers import TINY

ROOT = pathlib.Path(__file__).resolve().parents[1]
unpack = load_benchmark("device/unpack")
EVAL = "eval.protocols=[tracking] eval.trials=1 eval.tracking.vx_cmd=[0.5] eval.tracking.payloads_kg=[0] " \
       "eval.tracking.settle_s=0.2 eval.tracking.measure_s=0.4"  # fmt: skip


def study(tmp: pathlib.Path, call: str, *steps: str, **env) -> subprocess.CompletedProcess:
    """One call of study.sh from the repository root, its files in tmp/call (OUT)."""
    full = {
        **os.environ,
        "PATH": f"{pathlib.Path(sys.executable).parent}:{os.environ['PATH']}",
        "OUT": str(tmp / call),
        "HOLD": str(tmp / "hold"),
        "STAGED": "0",  # this environment, even in a checkout with a staged .device/b
        "PRESET": "quick",
        "EXTRA": " ".join([*TINY[1:], "train.iterations=2"]),
        **env,
    }
    return subprocess.run(
        ["bash", "benchmarks/device/study.sh", *steps], cwd=ROOT, env=full, capture_output=True, text=True,
        timeout=600,
    )  # fmt: skip


def test_a_kept_run_is_restored_elsewhere_and_trained_on(tmp_path):
    # wtw evaluated in its lane as soon as it is trained, beside ahc's training.
    first = study(tmp_path, "c1", "train:ahc:0+train:wtw:0,eval:wtw:0", WORK=str(tmp_path / "m1"), COMMIT="abc1",
                  KEEP_CKPT="ahc:0", PART_BYTES="20000", EVAL_EXTRA=EVAL)  # fmt: skip
    log = (tmp_path / "c1" / "log.txt").read_text()
    assert first.returncode == 0 and log.count("train rc=0") == 2, (first.stdout, first.stderr, log)
    assert "eval rc=0" in log and log.index("== train:wtw:0") < log.index("== eval:wtw:0"), log
    files = sorted(p.name for p in (tmp_path / "c1").iterdir())
    assert (
        "ahc_s0.ckpt.01" in files  # in parts, as a study run's 30 MB are
        and "wtw_s0.tgz" in files
        and not any(f.startswith("wtw_s0.ckpt") for f in files)
    )
    assert unpack.main([str(tmp_path / "c1"), str(tmp_path / "study"), "--hold", str(tmp_path / "hold")]) == 0

    # Another machine: nothing of the first one's work folder, the kept files in HOLD.
    second = study(tmp_path, "c2", "restore:ahc:0", "train:ahc:0", WORK=str(tmp_path / "m2"), COMMIT="abc2",
                   ITERS="3")  # fmt: skip
    log = (tmp_path / "c2" / "log.txt").read_text()
    assert second.returncode == 0 and "restore rc=0" in log and "train rc=0" in log, (second.stderr, log)
    assert unpack.main([str(tmp_path / "c2"), str(tmp_path / "study")]) == 0
    run = tmp_path / "study" / "ahc_s0"
    iterations = [line.split(",")[0] for line in (run / "metrics.csv").read_text().splitlines()[1:]]
    assert iterations == ["1", "2", "3"]
    machine = (run / "machine.txt").read_text()
    assert "commit abc1" in machine and "commit abc2" in machine and "cache/warp" not in machine
    said = [ln for ln in log.splitlines() if "portable checkpoint" in ln]
    assert len(said) == 1 and "every env reset" in said[0], log


def test_without_git_or_commit_it_refuses_to_train(tmp_path):
    refused = study(
        tmp_path, "c", "train:ahc:0", WORK=str(tmp_path / "m"), COMMIT="", GIT_DIR=str(tmp_path / "no")
    )
    assert refused.returncode == 2 and refused.stdout.strip().startswith("error: no git here"), refused
    assert not (tmp_path / "m").exists()
    # In a git checkout the commit is found.
    named = study(tmp_path, "d", "keep:ahc:0", WORK=str(tmp_path / "m"), COMMIT="")
    assert "commit " in (tmp_path / "d" / "machine.txt").read_text(), named


def test_a_train_step_stops_by_its_time_limit_not_a_signal(tmp_path):
    """A step's budget (SECS here) reaches the run as train.time_limit_s, 15 s short of it: the
    run stops with its checkpoint and exits 0 before the backstop's SIGINT."""
    done = study(tmp_path, "c", "train:ahc:0:30", WORK=str(tmp_path / "m"), COMMIT="abc",
                 EXTRA=" ".join([*TINY[1:], "train.iterations=1000000"]))  # fmt: skip
    log = (tmp_path / "c" / "log.txt").read_text()
    assert done.returncode == 0 and "train rc=0" in log and "warning:" not in log, log
    assert "train.time_limit_s=15: stopped after iteration" in log and "SIGINT" not in log, log
