"""`ahc export`: the TorchScript (and ONNX) policy reproduces the trained policy outside ahc; deploy.json
describes what a Go2 deploy script must feed it."""

import json
import os
import pathlib
import shutil
import subprocess
import sys
import textwrap

import pytest
import torch
from cli_helpers import TINY as BASE
from cli_helpers import run_ahc as ahc

from ahc.cli import main
from ahc.envs.observations import LAYOUT, OBS_DIM
from ahc.eval.config import run_config
from ahc.eval.policy import load_policy
from ahc.rundir import RunDir, load_checkpoint

TINY = [
    *BASE,
    "env.history=3",
]
H = 3


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> pathlib.Path:
    root = tmp_path_factory.mktemp("exportrun")
    ahc("train", *TINY, "train.iterations=2", f"run_root={root}", cwd=root)
    (run,) = [p for p in root.iterdir() if p.is_dir()]
    ahc("export", str(run), cwd=root)
    return run


def histories(n: int, obs_dim: int) -> torch.Tensor:
    """Random raw histories, large enough that the normaliser's clamp acts on some entries."""
    g = torch.Generator().manual_seed(7)
    return 3.0 * torch.randn(n, obs_dim, generator=g)


def trained(run: pathlib.Path):
    cfg = run_config(RunDir(run))
    return load_policy(cfg, load_checkpoint(RunDir(run)), torch.device("cpu"))


def reference_actions(run: pathlib.Path, x: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return trained(run).policy_inference()(x)


def test_export_writes_the_files(exported):
    out = exported / "export"
    assert sorted(p.name for p in out.iterdir()) == ["deploy.json", "policy.onnx", "policy.pt"]


def test_torchscript_round_trip_in_a_fresh_process_without_ahc(exported, tmp_path):
    x = histories(64, H * OBS_DIM)
    torch.save(x, tmp_path / "x.pt")
    script = textwrap.dedent(
        f"""
        import sys, torch
        policy = torch.jit.load({str(exported / "export" / "policy.pt")!r})
        x = torch.load({str(tmp_path / "x.pt")!r})
        with torch.no_grad():
            torch.save(policy(x), {str(tmp_path / "y.pt")!r})
            single = policy(x[:1])  # any batch size
        assert single.shape == (1, 12)
        print("ahc imported:", any(m == "ahc" or m.startswith("ahc.") for m in sys.modules))
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    assert "ahc imported: False" in proc.stdout
    got = torch.load(tmp_path / "y.pt")
    expected = reference_actions(exported, x)
    assert got.shape == (64, 12)
    torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-5)
    # Some inputs lie past the normaliser's clip, so the exported clamp was exercised.
    norm = trained(exported).obs_norm
    with torch.no_grad():
        assert (norm(x).abs() >= norm.clip).any()


def test_onnx_matches_the_policy(exported):
    ort = pytest.importorskip("onnxruntime")
    x = histories(32, H * OBS_DIM)
    session = ort.InferenceSession(
        str(exported / "export" / "policy.onnx"), providers=["CPUExecutionProvider"]
    )
    (inp,) = session.get_inputs()
    assert inp.name == "history"
    got = torch.from_numpy(session.run(["action"], {"history": x.numpy()})[0])
    torch.testing.assert_close(got, reference_actions(exported, x), rtol=1e-4, atol=1e-4)


def test_deploy_json_describes_inputs_and_actuation(exported):
    d = json.loads((exported / "export" / "deploy.json").read_text())
    obs = d["observation"]
    assert obs["history_length"] == H and obs["history_order"] == "oldest_first"
    assert [c["name"] for c in obs["layout"]] == [name for name, _ in LAYOUT]
    assert [c["width"] for c in obs["layout"]] == [w for _, w in LAYOUT]
    assert sum(c["width"] for c in obs["layout"]) == obs["dim_per_step"] == OBS_DIM
    assert d["policy"]["input"]["shape"] == ["batch", H * OBS_DIM]
    cfg = run_config(RunDir(exported))
    s = cfg.env.observation.scales
    command = next(c for c in obs["layout"] if c["name"] == "command")
    assert command["scale"] == [s.lin_vel, s.lin_vel, s.ang_vel]
    dof_vel = next(c for c in obs["layout"] if c["name"] == "dof_vel")
    assert dof_vel["scale"] == [s.dof_vel] * 12
    assert len(obs["scale"]) == OBS_DIM
    assert len(d["joint_names"]) == len(d["default_joint_pos"]) == 12 and d["joint_names"][0] == "FL_hip"
    a = d["action"]
    assert a["per_joint_scale"][:3] == [a["scale"] * a["hip_scale_factor"], a["scale"], a["scale"]]
    assert a["clip"] == cfg.env.action.clip
    assert d["pd"]["kp"] == cfg.robot.pd.kp and d["pd"]["kd"] == cfg.robot.pd.kd
    assert d["torque_limits"][:3] == [
        cfg.robot.torque_limits.hip,
        cfg.robot.torque_limits.thigh,
        cfg.robot.torque_limits.calf,
    ]
    assert d["control"]["rate_hz"] == pytest.approx(1.0 / (cfg.sim.dt * cfg.sim.decimation))
    assert list(d["behaviour"]["nominal"].values()) == list(cfg.env.behaviour.nominal)
    assert d["commands"]["scales"] == {"lin_vel": s.lin_vel, "ang_vel": s.ang_vel}
    assert d["checkpoint_iteration"] == 2


def test_without_onnx_only_torchscript_is_written_with_a_note(exported, tmp_path):
    run = tmp_path / "run"
    for part in (".hydra", "checkpoints"):
        shutil.copytree(exported / part, run / part)
    block = tmp_path / "block" / "onnx"
    block.mkdir(parents=True)
    (block / "__init__.py").write_text("raise ImportError('not installed (test)')\n")
    env = {"PYTHONPATH": os.pathsep.join([str(block.parent), os.environ.get("PYTHONPATH", "")])}
    proc = ahc("export", str(run), cwd=tmp_path, env=env)
    assert "policy.onnx skipped: the onnx package is not installed" in proc.stdout
    assert 'pip install -e ".[export]"' in proc.stdout, "the extra's brackets survive rich's markup"
    assert sorted(p.name for p in (run / "export").iterdir()) == ["deploy.json", "policy.pt"]


def test_export_takes_only_a_checkpoint(exported, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["export", str(exported), "eval.trials=3"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err == "error: eval.trials=3: ahc export takes only checkpoint=latest|policy|N|file"
