"""RUN/policy.pt (ahc.rl.policy_file): written with every checkpoint, enough for `ahc eval`,
`ahc play` and `ahc export` in a run folder without checkpoints/, and loadable by a script of
one's own with the recipe docs/design.md gives (run here as written there)."""

import json
import pathlib
import re
import shutil

import pytest
import torch
from cli_helpers import one_line_error, only_run
from cli_helpers import run_ahc as ahc
from test_eval_cli import FAST, TINY

from ahc.eval.config import run_config
from ahc.eval.policy import policy_modules
from ahc.rl import policy_file
from ahc.rundir import RunDir, load_checkpoint

REPO = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> pathlib.Path:
    """test_eval_cli's tiny run: 2 iterations, a checkpoint (and policy.pt) after each."""
    root = tmp_path_factory.mktemp("policyrun")
    ahc("train", *TINY, "train.iterations=2", f"run_root={root}", cwd=root)
    return only_run(root)


@pytest.fixture(scope="module")
def kept(run_dir, tmp_path_factory) -> pathlib.Path:
    """The run as results/ keeps it: everything but checkpoints/ and tb/."""
    dest = tmp_path_factory.mktemp("kept") / run_dir.name
    shutil.copytree(run_dir, dest, ignore=shutil.ignore_patterns("checkpoints", "tb", "eval"))
    return dest


def test_the_policy_file_is_latest_pts_policy_without_the_rest(run_dir):
    state = torch.load(run_dir / "policy.pt", weights_only=True)  # plain values and tensors
    assert set(state) == set(policy_file.KEYS)
    assert (state["format"], state["version"], state["iteration"]) == ("ahc-policy", 1, 2)
    ckpt = load_checkpoint(RunDir(run_dir))
    model = ckpt["ppo"]["model"]
    assert not any(k.startswith("critic") for k in state["actor"] | state["adaptation"])
    for k, v in state["actor"].items():
        assert torch.equal(v, model[f"actor.net.{k}"].cpu()), k
    for k, v in state["adaptation"].items():
        assert torch.equal(v, model[f"adaptation.net.{k}"].cpu()), k
    assert torch.equal(state["obs_norm"]["mean"], model["obs_norm.mean"].cpu())
    assert torch.equal(state["obs_norm"]["std"], model["obs_norm.std"].cpu())
    assert (run_dir / "policy.pt").stat().st_size < (run_dir / "checkpoints" / "latest.pt").stat().st_size / 2


def test_ahc_eval_of_a_kept_run_gives_what_its_checkpoint_gives(run_dir, kept, tmp_path):
    ahc("eval", str(run_dir), *FAST, cwd=tmp_path)
    proc = ahc("eval", str(kept), *FAST, cwd=tmp_path)
    assert "policy.pt, iteration 2" in proc.stdout
    for name in ("max_speed.csv", "tracking.csv", "energy.csv", "max_payload.csv"):
        assert (kept / "eval" / name).read_text() == (run_dir / "eval" / name).read_text(), name
    info = json.loads((kept / "eval" / "eval.json").read_text())
    assert info["policy_file"] == "policy.pt" and info["checkpoint_iteration"] == 2
    assert json.loads((run_dir / "eval" / "eval.json").read_text())["policy_file"] == "checkpoints/latest.pt"


def test_export_reads_the_policy_file_too(kept, tmp_path):
    ahc("export", str(kept), cwd=tmp_path)
    deploy = json.loads((kept / "export" / "deploy.json").read_text())
    assert deploy["checkpoint_iteration"] == 2 and (kept / "export" / "policy.pt").is_file()


def test_a_kept_run_without_or_with_a_bad_policy_file_is_one_line(kept, tmp_path, capsys):
    bare = tmp_path / "bare"
    shutil.copytree(kept, bare, ignore=shutil.ignore_patterns("policy.pt"))
    assert "no checkpoint latest.pt in checkpoints/ and no policy.pt" in one_line_error(
        capsys, "eval", str(bare)
    )
    assert "no policy file policy.pt" in one_line_error(capsys, "eval", str(bare), "checkpoint=policy")
    (bare / "policy.pt").write_bytes(b"not a torch file")
    assert "corrupt policy file" in one_line_error(capsys, "eval", str(bare))
    torch.save({"format": "something else"}, bare / "policy.pt")
    assert "not an ahc policy file" in one_line_error(capsys, "export", str(bare))


def _recipe() -> str:
    """The code block of docs/design.md's "The policy file"."""
    text = (REPO / "docs" / "design.md").read_text()
    section = text[text.index("### The policy file") :]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_documented_recipe_loads_the_policy_and_steps_the_env(kept):
    scope = {"RUN": str(kept)}
    exec(compile(_recipe(), "docs/design.md", "exec"), scope)  # noqa: S102 - the docs' own code
    # Its policy is ahc's: the same actions on the histories it saw and on random ones.
    cfg = run_config(RunDir(kept))
    ours, _, source = policy_modules(RunDir(kept), cfg, torch.device("cpu"))
    assert source == "policy.pt"
    x = torch.randn(64, scope["p"]["obs_dim"]) * 3
    with torch.no_grad():
        assert torch.allclose(scope["policy"](x), ours.policy_inference()(x), atol=1e-6)
    speed, fell = scope["speed"], scope["fell"]
    assert speed.shape == (4,) and torch.isfinite(speed).all() and fell.dtype == torch.bool
