"""What a user reads: the examples name the variants as the README does, a run ends with its
figures and the next commands, a stop says how to resume, a finished run says how to train on,
a missing extra names its `pip install`, and `ahc play` idles with no browser."""

import re
import signal
import subprocess
import sys

import pytest
from cli_helpers import TINY, one_line_error, only_run
from cli_helpers import run_ahc as ahc

from ahc.rundir import RunDir, load_checkpoint


def help_text(*command) -> str:
    return ahc(*command, "--help", cwd=".").stdout


def test_the_examples_call_the_baseline_by_its_variant():
    import pathlib

    readme = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    for text in (help_text("train"), help_text("ablate"), readme):
        for line in text.splitlines():
            comment = line.partition("#")[2]
            if "ahc " in line and re.search(r"\bWTW\b|Walk-These-Ways", comment):
                # `curriculum=grid gate=off` is not WTW: variant=wtw also sets payload and success.rule.
                assert "variant=wtw" in line or "paper" in line, line
    assert "variant=wtw" in help_text("train")


def test_a_finished_run_ends_with_its_figures_and_the_next_commands(tmp_path):
    proc = ahc(
        "train",
        *TINY,
        "env.history=2",
        "train.iterations=2",
        "logger=none",
        f"run_root={tmp_path}",
        cwd=tmp_path,
    )
    run = only_run(tmp_path)
    out = proc.stdout + proc.stderr
    assert "done: 2 iterations" in out and "command area" in out and "payload stage" in out, out
    assert f"run folder {run.name}" in out or f"run folder {run}" in out, out
    for command in ("ahc eval", "ahc report", "ahc play", "train.iterations=4"):
        assert command in out, (command, out)
    # Resumed once it is done: nothing trained, and how to train on.
    before = load_checkpoint(RunDir(run))["iteration"]
    proc = ahc("train", f"resume={run}", cwd=tmp_path)
    out = proc.stdout + proc.stderr
    assert "has trained its 2 iterations (train.iterations=2)" in out and "train.iterations=4" in out, out
    assert "done:" not in out and load_checkpoint(RunDir(run))["iteration"] == before


def test_ctrl_c_says_how_to_resume(tmp_path):
    from test_train_cli import start_training, wait_for_rows

    proc = start_training(tmp_path, "train.iterations=50", "logger=none")
    wait_for_rows(tmp_path, 1, proc=proc)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=300)
    run = only_run(tmp_path)
    assert proc.returncode == 130 and "SIGINT: stopped after iteration" in out, out
    assert f"continue with `ahc train resume={run.name}" in out or f"resume={run}`" in out, out


def test_a_missing_launcher_names_the_extra_that_installs_it(tmp_path):
    # The plugins hidden as in a checkout installed without the sweep extra (set-up command 1).
    hide = "import sys; sys.modules['hydra_plugins.hydra_joblib_launcher'] = None; "
    hide += "sys.modules['hydra_plugins.hydra_submitit_launcher'] = None; from ahc.cli import main; "
    for launcher, package in (("joblib", "hydra-joblib-launcher"), ("slurm_gpu", "hydra-submitit-launcher")):
        args = ["train", "-m", f"hydra/launcher={launcher}", "seed=0,1", *TINY, f"run_root={tmp_path}"]
        proc = subprocess.run(
            [sys.executable, "-c", hide + f"main({args!r})"],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=300,
        )
        err = proc.stderr.strip()
        assert proc.returncode == 2 and err.startswith("error:") and "\n" not in err, (proc.returncode, err)
        assert (
            f"hydra/launcher={launcher}" in err and 'pip install -e ".[sweep]"' in err and package in err
        ), err
    assert list(tmp_path.iterdir()) == []


def test_a_gpu_preset_on_a_cpu_points_at_the_cpu_preset(capsys, tmp_path, monkeypatch):
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    monkeypatch.chdir(tmp_path)
    for preset in ("paper", "study"):
        err = one_line_error(capsys, "train", f"experiment={preset}", f"run_root={tmp_path}")
        assert f"experiment={preset} is sized for a GPU" in err and "experiment=quick" in err, err
        assert "sim=mujoco" not in err, "the CPU simulator at the GPU preset's size never finishes"
    assert list(tmp_path.iterdir()) == []


class _Value:
    def __init__(self, value):
        self.value = value


class _Session:
    dt, steps = 0.02, 0

    def step(self):
        self.steps += 1

    def body_poses(self):
        return None, None


class _Gui:
    paused, speed, follow, followed = _Value(False), _Value(1.0), _Value(False), 0

    def apply(self):
        pass

    def show(self, real_speed):
        pass


class _Scene:
    def update(self, pos, quat, *, env, follow):
        pass


def test_play_does_not_step_while_no_browser_is_connected():
    import time

    from omegaconf import OmegaConf

    from ahc.play.server import _loop

    session, pcfg = _Session(), OmegaConf.create({"fps": 30.0, "readout_hz": 5.0})
    clients, start = {"n": 0}, time.perf_counter()

    def connected():
        elapsed = time.perf_counter() - start
        if elapsed > 1.0:
            raise KeyboardInterrupt
        clients["n"] = session.steps if elapsed < 0.5 else clients["n"]
        return elapsed >= 0.5  # a browser connects half a second in

    with pytest.raises(KeyboardInterrupt):
        _loop(session, _Gui(), _Scene(), pcfg, connected=connected)
    assert clients["n"] == 0, "stepped with no browser connected"
    # Connected, it steps in real time from then on, without catching up the idle half second.
    assert 0.3 / session.dt <= session.steps <= 0.6 / session.dt + 2, session.steps
