"""`ahc eval` through the CLI: the CSVs and eval.json on a tiny trained run, checkpoint choice, the video,
and one-line errors with exit code 2."""

import csv
import json
import os
import pathlib
import shutil
import subprocess
import sys

import pytest
from cli_helpers import TINY as BASE
from cli_helpers import one_line_error
from cli_helpers import run_ahc as ahc

from ahc.cli import main

TINY = [
    *BASE,
    "env.history=2",
    "train.checkpoint_every=1",
]
# Every protocol, one trial, about a second of simulated time each.
FAST = [
    "eval.trials=1",
    "eval.max_speed.payloads_kg=[0,10]",
    "eval.max_speed.vx_stop=0.5",
    "eval.max_speed.ramp_rate=1.0",
    "eval.max_speed.hold_s=0.2",
    "eval.max_speed.window_s=0.2",
    "eval.tracking.vx_cmd=[0.5,1.0]",
    "eval.tracking.payloads_kg=[0,5]",
    "eval.tracking.settle_s=0.2",
    "eval.tracking.measure_s=0.4",
    "eval.energy.vx_cmd=[1.0,2.0]",
    "eval.energy.payloads_kg=[0]",
    "eval.energy.settle_s=0.2",
    "eval.energy.measure_s=0.4",
    "eval.max_payload.payloads_kg=[13,14]",
    "eval.max_payload.settle_s=0.2",
    "eval.max_payload.course_s=0.6",
]
TORQUE = ["torque_limited", "torque_frac", "failure"]
COLUMNS = {
    "max_speed.csv": ["payload_kg", "trial", "max_speed", "fell", *TORQUE],
    "tracking.csv": ["vx_cmd", "payload_kg", "trial", "rmse", "fell"],
    "energy.csv": ["vx_cmd", "payload_kg", "trial", "power_w", "cot", "mean_speed", "fell"],
    "max_payload.csv": ["payload_kg", "trial", "mean_speed", "failed", "progress_m", "lateral_m", *TORQUE],
}
METRIC = {
    "max_speed.csv": "max_speed",
    "tracking.csv": "rmse",
    "energy.csv": "mean_speed",
    "max_payload.csv": "mean_speed",
}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> pathlib.Path:
    """A 2-iteration run with checkpoints at iterations 1 and 2."""
    root = tmp_path_factory.mktemp("evalrun")
    ahc("train", *TINY, "train.iterations=2", f"run_root={root}", cwd=root)
    (run,) = [p for p in root.iterdir() if p.is_dir()]
    return run


def read_csv(path: pathlib.Path):
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        return header, list(reader)


def test_eval_writes_every_csv_with_exact_columns_and_eval_json(run_dir, tmp_path):
    proc = ahc("eval", str(run_dir), *FAST, cwd=tmp_path)
    out = run_dir / "eval"
    assert sorted(p.name for p in out.iterdir()) == sorted([*COLUMNS, "eval.json"])
    n_rows = {"max_speed.csv": 2, "tracking.csv": 4, "energy.csv": 2, "max_payload.csv": 2}
    for name, columns in COLUMNS.items():
        header, rows = read_csv(out / name)
        assert header == columns, name
        assert len(rows) == n_rows[name], name
        for row in rows:
            values = dict(zip(header, row, strict=True))
            assert values.get("fell", values.get("failed")) in ("0", "1")
            float(values[METRIC[name]])  # the metric column parses (nan / inf included)
            if "failure" in values:
                assert values["failure"] in (
                    "none",
                    "torque_limit",
                    "fall",
                    "slow",
                    "no_progress",
                    "lateral_drift",
                )
                assert values["torque_limited"] in ("0", "1") and 0 <= float(values["torque_frac"]) <= 1
    info = json.loads((out / "eval.json").read_text())
    assert info["checkpoint"] == "latest" and info["checkpoint_iteration"] == 2
    assert info["device"] == "cpu" and info["sim"] == "mujoco" and info["wall_time_s"] > 0
    assert set(info["protocols"]) == {"max_speed", "tracking", "energy", "max_payload"}
    assert info["protocols"]["tracking"]["settings"]["vx_cmd"] == [0.5, 1.0]
    assert info["protocols"]["max_speed"]["settings"]["trials"] == 1
    assert info["physics"] == {
        "domain_randomization": False,
        "pushes": False,
        "init_noise": True,
        "observation_noise": True,
    }
    # A summary table per protocol; plain progress lines off a terminal; no traceback.
    for title in ("max_speed: means", "tracking: means", "energy: means", "max_payload: means"):
        assert title in proc.stdout, title
    # Both capacities under one name each, in the tables and in eval.json.
    for name in ("max payload (Fig 5)", "payload capacity at 1 m/s (Table II)"):
        assert name in proc.stdout, name
    caps = info["max_payload_kg"]
    assert caps["max_speed"]["name"] == "max payload (Fig 5)" and caps["max_payload"]["kg"] is None
    # A 2-iteration policy carries nothing: every trial failed, the 50 % payload is below the grid.
    for name, cap in caps.items():
        assert cap["fifty"]["status"] == "below" and cap["fifty"]["hi"] == cap["fifty"]["grid_kg"][0], name
        assert sum(cap["failure_modes"].values()) == 2 and cap["failure_modes"]["none"] == 0, name
        assert cap["first_failed_kg"] == cap["fifty"]["grid_kg"][0]
    assert set(caps["max_speed"]["by_carried_speed"]) == {"0.2", "0.5", "1", "2"}
    assert info["torque_limit"] == {"window_s": 1.0, "max_fraction": 0.5, "tolerance": 0.02}
    assert "50 % failure payload: < 0 kg (every trial failed)" in proc.stdout
    assert "eval tracking" in proc.stdout and "Traceback" not in proc.stderr


def test_named_checkpoint_and_protocol_subset(run_dir):
    main_ok([str(run_dir), "checkpoint=1", "eval.protocols=[max_speed]", *FAST])
    info = json.loads((run_dir / "eval" / "eval.json").read_text())
    assert info["protocols"]["max_speed"]["checkpoint_iteration"] == 1
    assert info["checkpoint"] == "1" and info["eval"]["protocols"] == ["max_speed"]


def main_ok(args):
    try:
        main(["eval", *args])
    except SystemExit as exc:
        assert exc.code in (0, None), exc.code


def test_a_run_without_checkpoint_is_one_line(run_dir, tmp_path, capsys):
    bare = tmp_path / "bare"
    shutil.copytree(run_dir / ".hydra", bare / ".hydra")
    assert "no checkpoint latest.pt" in one_line_error(capsys, "eval", str(bare))
    assert "no checkpoint iter_000007.pt" in one_line_error(capsys, "eval", str(run_dir), "checkpoint=7")
    assert "no such run folder" in one_line_error(capsys, "eval", str(tmp_path / "nowhere"))
    assert "not a run folder" in one_line_error(capsys, "eval", str(tmp_path))
    assert "no checkpoint" in one_line_error(capsys, "export", str(bare))


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("eval.protocols=[max_speed,sprint]", "unknown protocol 'sprint'"),
        ("eval.protocols=[]", "nothing to do"),
        ("eval.trials=0", "eval.trials=0"),
        ("eval.tracking.trials=-3", "eval.tracking.trials=-3"),
        ("eval.max_speed.ramp_rate=-1", "eval.max_speed.ramp_rate=-1: must be > 0"),
        ("eval.max_speed.payloads_kg=[0,-5]", "must be >= 0"),
        ("eval.max_payload.course_s=1", "must be > settle_s"),
        ("eval.video.width=641", "must be even"),
        ("eval.video.fps=500", "at most the control rate"),
        ("eval.nope=1", "eval.nope"),
        ("checkpoint=../x.pt", "not a path"),
    ],
)
def test_bad_eval_values_are_one_line(run_dir, capsys, override, expected):
    assert expected in one_line_error(capsys, "eval", str(run_dir), override)


def test_errors_through_the_real_cli_have_no_traceback(run_dir, tmp_path):
    proc = ahc("eval", str(run_dir), "eval.protocols=[fly]", cwd=tmp_path, check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "error: eval.protocols: unknown protocol 'fly'; known: max_speed, tracking, energy, max_payload"
    ]


def test_eval_imports_mujoco_only_after_choosing_its_gl_backend():
    # mujoco reads MUJOCO_GL once, when first imported: importing the eval must not import it
    # before ahc.eval.video.configure_gl has set it, or a video picks the wrong backend.
    code = "import sys, ahc.eval.runner; print(sorted(m for m in sys.modules if m.split('.')[0] == 'mujoco'))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[]"


def test_video_is_an_mp4_with_the_requested_frames(run_dir, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    args = [
        "eval",
        str(run_dir),
        "video=true",
        "eval.protocols=[]",
        "eval.video.seconds=0.4",
        "eval.video.fps=10",
        "eval.video.width=160",
        "eval.video.height=120",
        "eval.video.vx=1.5",
        "eval.video.payload_kg=12",
    ]
    proc = subprocess.run(
        [sys.executable, "-m", "ahc.cli", *args],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    if proc.returncode == 2 and "could not render" in proc.stderr:
        pytest.skip(f"no offscreen OpenGL here: {proc.stderr.strip()}")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    mp4 = run_dir / "eval" / "video_vx1.5_p12kg.mp4"
    assert (run_dir / "eval" / "video_vx1.5_p12kg.png").is_file()
    import imageio_ffmpeg

    frames = imageio_ffmpeg.read_frames(str(mp4))
    meta = next(frames)
    assert tuple(meta["size"]) == (160, 120) and meta["fps"] == pytest.approx(10.0)
    assert sum(1 for _ in frames) == 4  # 0.4 s at 10 frames/s
    info = json.loads((run_dir / "eval" / "eval.json").read_text())
    assert info["video"]["files"] == [mp4.name, "video_vx1.5_p12kg.png"]


def test_video_without_the_encoder_says_what_to_install(run_dir, tmp_path):
    # Shadow imageio_ffmpeg with a package that fails to import, as on an install without [video].
    block = tmp_path / "block" / "imageio_ffmpeg"
    block.mkdir(parents=True)
    (block / "__init__.py").write_text("raise ImportError('not installed (test)')\n")
    env = {"PYTHONPATH": os.pathsep.join([str(block.parent), os.environ.get("PYTHONPATH", "")])}
    proc = ahc("eval", str(run_dir), "video=true", cwd=tmp_path, env=env, check=False)
    assert proc.returncode == 2
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith("error: video=true needs an mp4 encoder") and ".[video]" in line


def test_an_interrupted_eval_keeps_the_protocols_it_finished(run_dir, tmp_path, monkeypatch):
    """A time limit or a lost machine mid-eval: the finished protocols' CSVs and their entry in
    eval.json (with the checkpoint they used) stay, so the report can still read them."""
    from ahc.eval import protocols

    run = tmp_path / "run"
    shutil.copytree(run_dir, run, ignore=shutil.ignore_patterns("eval"))

    def interrupted(ev, pcfg):
        raise KeyboardInterrupt

    monkeypatch.setitem(protocols.RUNNERS, "tracking", interrupted)
    with pytest.raises((KeyboardInterrupt, SystemExit)):
        main(["eval", str(run), "eval.protocols=[max_speed,tracking]", *FAST])
    info = json.loads((run / "eval" / "eval.json").read_text())
    assert list(info["protocols"]) == ["max_speed"]
    assert info["protocols"]["max_speed"]["checkpoint_iteration"] == 2
    assert (run / "eval" / "max_speed.csv").is_file() and not (run / "eval" / "tracking.csv").exists()
