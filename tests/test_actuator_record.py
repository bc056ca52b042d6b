"""Which actuator-network file a run trained with (RUN/actuator.json, ahc.actuator_record):
the file is the user's and lies outside the run, so resuming or evaluating the run under another
file at the same path is one error line before anything is rewritten; another file named on
purpose is evaluated with a warning; the file may move; a run older than the record gets one at
its next resume, saying from which iteration it holds.

Needs Walk-These-Ways' Go1 network beside the checkout (../shared/actuator_nets/unitree_go1.pt,
as in CI); without it the tests skip, saying so.
"""

import hashlib
import json
import logging
import pathlib
import shutil

import pytest
import torch
from cli_helpers import TINY, rows
from cli_helpers import run_ahc as ahc
from test_eval_cli import FAST
from test_run_folder import one_error_line, snapshot

from ahc.actuator_record import RECORD
from ahc.errors import ConfigError
from ahc.eval.config import run_config
from ahc.rundir import RunDir

NET = pathlib.Path(__file__).resolve().parents[2] / "shared" / "actuator_nets" / "unitree_go1.pt"
pytestmark = pytest.mark.skipif(
    not NET.is_file(), reason=f"no actuator network at {NET} (test data beside the checkout)"
)


def sha(path: pathlib.Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def another_network(path: pathlib.Path, out: pathlib.Path) -> pathlib.Path:
    """The network at ``path`` with one bias changed by 1 %: a valid file, another actuator."""
    module = torch.jit.load(str(path), map_location="cpu")
    with torch.no_grad():
        next(b for n, b in module.named_parameters() if n.endswith("bias")).mul_(1.01)
    module.save(str(out))
    return out


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """(a run of actuator=network trained 2 iterations, the network file at the path it names)."""
    root = tmp_path_factory.mktemp("record")
    net = pathlib.Path(shutil.copy(NET, root / "net.pt"))
    run = root / "run"
    ahc(
        "train",
        *TINY,
        "train.iterations=2",
        "actuator=network",
        f"actuator.path={net}",
        f"hydra.run.dir={run}",
        cwd=root,
    )
    return run, net


@pytest.fixture
def swapped(trained, tmp_path):
    """Another network file at the run's own path for the test's length."""
    _, net = trained
    original = net.read_bytes()
    another_network(NET, tmp_path / "other.pt").replace(net)
    yield net
    net.write_bytes(original)


def test_a_network_run_records_the_file_it_trained_with(trained):
    run, net = trained
    facts = json.loads((run / RECORD).read_text())
    assert facts == {"path": str(net.resolve()), "sha256": sha(NET)}


def test_resuming_under_another_file_at_its_path_is_refused_and_changes_nothing(trained, swapped, tmp_path):
    run = pathlib.Path(shutil.copytree(trained[0], tmp_path / "run"))
    before = snapshot(run)
    proc = ahc("train", f"resume={run}", "train.iterations=3", cwd=tmp_path, check=False)
    one_error_line(proc, "is not the network run trained with", "point actuator.path at the run's own file")
    assert snapshot(run) == before


def test_evaluating_under_another_file_is_refused_unless_named(trained, swapped, tmp_path, caplog):
    run = RunDir(trained[0])
    with pytest.raises(ConfigError, match="is not the network run trained with"):
        run_config(run)
    proc = ahc("eval", str(run.root), cwd=tmp_path, check=False)
    one_error_line(proc, "is not the network run trained with")
    assert not run.eval.exists()
    other = another_network(NET, tmp_path / "elsewhere.pt")
    with caplog.at_level(logging.WARNING, logger="ahc.actuator_record"):
        cfg = run_config(run, [f"actuator.path={other}"])
    assert cfg.actuator.path == str(other)
    assert "evaluating under another network, as asked" in caplog.text
    # eval.json names the file each protocol ran with.
    copy = pathlib.Path(shutil.copytree(run.root, tmp_path / "run"))
    ahc("eval", str(copy), f"actuator.path={other}", "eval.protocols=[tracking]", *FAST, cwd=tmp_path)
    entry = json.loads((copy / "eval" / "eval.json").read_text())["protocols"]["tracking"]
    assert (entry["actuator"], entry["actuator_sha256"]) == ("network", sha(other))


def test_a_run_older_than_the_record_gets_one_and_the_file_may_move(trained, tmp_path):
    run = pathlib.Path(shutil.copytree(trained[0], tmp_path / "run"))
    (run / RECORD).unlink()
    moved = pathlib.Path(shutil.copy(NET, tmp_path / "moved.pt"))
    ahc("train", f"resume={run}", "train.iterations=3", f"actuator.path={moved}", cwd=tmp_path)
    facts = json.loads((run / RECORD).read_text())
    assert facts == {"path": str(moved.resolve()), "sha256": sha(NET), "since_iteration": 2}
    # The same bytes anywhere resume; the record keeps where the run first said it was.
    again = pathlib.Path(shutil.copy(NET, tmp_path / "again.pt"))
    ahc("train", f"resume={run}", "train.iterations=4", f"actuator.path={again}", cwd=tmp_path)
    assert [r["iteration"] for r in rows(run)] == ["1", "2", "3", "4"]
    assert json.loads((run / RECORD).read_text()) == facts


def test_a_record_that_cannot_be_written_is_one_write_error(tmp_path, monkeypatch):
    import errno

    from omegaconf import OmegaConf

    from ahc.actuator_record import record
    from ahc.errors import WriteError

    def full(self, *_a, **_k):
        raise OSError(errno.ENOSPC, "No space left on device", str(self))

    monkeypatch.setattr(pathlib.Path, "write_text", full)
    with pytest.raises(WriteError, match="cannot write the run's actuator.json: .*No space left on device"):
        record(tmp_path, OmegaConf.create({"name": "network", "path": str(NET)}))
    assert list(tmp_path.iterdir()) == []
