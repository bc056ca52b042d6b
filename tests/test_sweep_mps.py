"""CUDA MPS for sweep jobs sharing a GPU (ahc/sweep.py), against a stand-in for
nvidia-cuda-mps-control that keeps its daemon's state in a file and logs every call."""

import logging
import stat
import textwrap

import pytest
from cli_helpers import TINY
from cli_helpers import run_ahc as ahc

from ahc import sweep
from ahc.errors import ConfigError

FAKE = textwrap.dedent(
    """\
    #!/bin/sh
    d="$(dirname "$0")"
    if [ "$1" = "-d" ]; then
      [ -f "$d/running" ] && { echo "An instance of this daemon is already running" >&2; exit 1; }
      touch "$d/running"; echo "start CUDA_VISIBLE_DEVICES=${CUDA_VISIBLE_DEVICES-unset}" >> "$d/calls"; exit 0
    fi
    read cmd; echo "$cmd" >> "$d/calls"
    [ -f "$d/running" ] || { echo "Cannot find MPS control daemon process" >&2; exit 1; }
    [ "$cmd" = quit ] && rm "$d/running"
    exit 0
    """
)


@pytest.fixture
def mps_bin(tmp_path, monkeypatch):
    """A folder with the stand-in first on PATH (its calls in ``calls``, its daemon's in ``running``)."""
    d = tmp_path / "bin"
    d.mkdir()
    exe = d / sweep.MPS_CONTROL
    exe.write_text(FAKE)
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("PATH", f"{d}:/usr/bin:/bin")
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "3")
    return d


def calls(d) -> list[str]:
    return (d / "calls").read_text().splitlines() if (d / "calls").exists() else []


def test_shared_gpus_start_mps_and_the_sweep_stops_what_it_started(mps_bin):
    cb = sweep.PinGpus(gpus=[3], gpus_per_job=0.5)
    cb.on_multirun_start(config=None)
    assert (mps_bin / "running").exists()
    # The daemon sees every GPU, so a slot's CUDA_VISIBLE_DEVICES=3 means the same GPU under it.
    assert calls(mps_bin) == ["start CUDA_VISIBLE_DEVICES=unset"]
    cb.on_multirun_end(config=None)
    assert not (mps_bin / "running").exists()
    assert calls(mps_bin)[-1] == "quit"


def test_a_daemon_already_running_is_used_and_left_running(mps_bin):
    (mps_bin / "running").touch()
    cb = sweep.PinGpus(gpus=[3], gpus_per_job=0.5)
    cb.on_multirun_start(config=None)
    cb.on_multirun_end(config=None)
    assert (mps_bin / "running").exists()
    assert "quit" not in calls(mps_bin)


def test_whole_gpus_or_mps_false_never_touch_mps(mps_bin, caplog):
    for cb in (
        sweep.PinGpus(gpus=[3, 4], gpus_per_job=1),
        sweep.PinGpus(gpus=[3], gpus_per_job=0.5, mps=False),
    ):
        with caplog.at_level(logging.WARNING, logger="ahc.sweep"):
            cb.on_multirun_start(config=None)
        cb.on_multirun_end(config=None)
    assert calls(mps_bin) == []
    assert [r.getMessage() for r in caplog.records if "time-slice" in r.getMessage()], "mps=false still warns"


def test_without_mps_the_sweep_warns_of_the_price(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("PATH", str(tmp_path))  # no nvidia-cuda-mps-control
    with caplog.at_level(logging.WARNING, logger="ahc.sweep"):
        sweep.PinGpus(gpus=[3], gpus_per_job=0.33).on_multirun_start(config=None)
    warned = " ".join(r.getMessage() for r in caplog.records)
    assert "without CUDA MPS" in warned and "as one job alone" in warned
    for bad in ("sometimes", True):
        with pytest.raises(ConfigError, match="auto or false"):
            sweep.gpu_slots([3], 0.5, bad)


def test_a_bad_mps_value_is_one_error_line(tmp_path):
    proc = ahc("train", "-m", "hydra/launcher=joblib_gpu", "hydra.callbacks.pin_gpus.gpus=[3]",
               "hydra.callbacks.pin_gpus.mps=sometimes", "seed=0,1", *TINY, f"run_root={tmp_path / 'runs'}",
               cwd=tmp_path, check=False)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "auto or false" in lines[0], proc.stderr
    assert not (tmp_path / "runs").exists()


def test_joblib_gpu_sweep_sharing_a_gpu_runs_under_mps(mps_bin, tmp_path):
    env = {"OMP_NUM_THREADS": "1", "PATH": f"{mps_bin}:/usr/bin:/bin"}
    ahc("train", "-m", "hydra/launcher=joblib_gpu", "hydra.callbacks.pin_gpus.gpus=[3]",
        "hydra.callbacks.pin_gpus.gpus_per_job=0.5", "seed=0,1", *TINY, "train.iterations=1",
        f"hydra.sweep.dir={tmp_path / 'sweep'}", "hydra.sweep.subdir=${hydra.job.num}", cwd=tmp_path, env=env)  # fmt: skip
    logs = sorted((tmp_path / "sweep").glob("*/train.log"))
    assert len(logs) == 2 and all("CUDA_VISIBLE_DEVICES=3 " in p.read_text() for p in logs)
    assert calls(mps_bin)[0].startswith("start") and calls(mps_bin)[-1] == "quit"
    assert not (mps_bin / "running").exists()
