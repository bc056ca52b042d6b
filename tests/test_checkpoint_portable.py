"""Portable checkpoints (`ahc portable`, ahc.portable): a run carried to another machine as its
checkpoint less the per-env state resumes from that file alone, with the shared state it saved
and every env reset; a damaged or mismatched one is one line; nothing per env gets into it."""

import pathlib
import random
import shutil

import pytest
import torch
from cli_helpers import one_line_error, rows
from cli_helpers import run_ahc as ahc
from test_run_folder import flip, one_error_line, snapshot
from test_train_cli import TINY, assert_rows_match

from ahc.config import compose
from ahc.placement import Placement
from ahc.portable import strip
from ahc.rundir import PORTABLE, RunDir, find_checkpoint, is_portable, read_checkpoint, save_checkpoint
from ahc.training import Trainer

NET = pathlib.Path(__file__).resolve().parents[2] / "shared" / "actuator_nets" / "unitree_go1.pt"


@pytest.fixture(scope="module")
def carried(tmp_path_factory):
    """(the run trained 2 iterations, a copy of it whose only checkpoint is its portable one: what
    study.sh's restore step lays out on a fresh machine)."""
    root = tmp_path_factory.mktemp("carried")
    source = root / "source"
    ahc("train", *TINY, "train.iterations=2", f"hydra.run.dir={source}", cwd=root)
    said = ahc("portable", str(source), cwd=root).stdout
    assert f"wrote {source / 'checkpoints' / PORTABLE}: iteration 2" in said, said
    run = root / "carried"
    shutil.copytree(source, run, ignore=shutil.ignore_patterns("checkpoints", "tb", ".ahc.lock"))
    (run / "checkpoints").mkdir()
    shutil.copy(source / "checkpoints" / PORTABLE, run / "checkpoints" / PORTABLE)
    return source, run


def copy_of(run: pathlib.Path, where: pathlib.Path) -> pathlib.Path:
    return pathlib.Path(shutil.copytree(run, where / run.name))


@pytest.fixture
def keep_threads():
    """Trainer sets torch's thread count (torch_threads); the tests after these keep theirs."""
    n = torch.get_num_threads()
    yield
    torch.set_num_threads(n)


def assert_same(a, b, where: str) -> None:
    """Equal trees of dicts, lists, tensors (bit for bit) and Python values."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.shape == b.shape and a.dtype == b.dtype, where
        assert torch.equal(a.cpu(), b.cpu()), where
    elif isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), (where, sorted(a), sorted(b))
        for k in a:
            assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and a != a:
        assert isinstance(b, float) and b != b, (where, a, b)
    else:
        assert a == b, (where, a, b)


def test_the_portable_checkpoint_alone_resumes_the_run(carried, tmp_path):
    source, kept = carried
    run = copy_of(kept, tmp_path)
    proc = ahc("train", f"resume={run}", "train.iterations=4", cwd=tmp_path)
    log = proc.stdout + proc.stderr
    said = [ln for ln in log.splitlines() if "portable checkpoint" in ln]
    assert len(said) == 1 and "every env reset" in said[0] and "not bit for bit" in said[0], log
    got = rows(run)
    assert [r["iteration"] for r in got] == ["1", "2", "3", "4"]
    assert_rows_match(got[:2], rows(source))
    per_iteration = int(got[0]["env_steps"])
    assert [int(r["env_steps"]) for r in got] == [i * per_iteration for i in (1, 2, 3, 4)]
    path, ckpt = find_checkpoint(RunDir(run))
    assert path.name == "latest.pt" and ckpt["iteration"] == 4 and not is_portable(ckpt)
    saved = read_checkpoint(run / "checkpoints" / PORTABLE)["ppo"]["model"]
    moved = [k for k in saved if not torch.equal(saved[k], ckpt["ppo"]["model"][k])]
    assert "actor.net.0.weight" in moved, "two more iterations of PPO changed the policy"


def test_loading_restores_the_shared_state_and_resets_every_env(carried, tmp_path, monkeypatch, keep_threads):
    source, kept = carried
    portable = read_checkpoint(kept / "checkpoints" / PORTABLE)
    whole = read_checkpoint(source / "checkpoints" / "latest.pt")
    cfg = compose([*TINY, "train.iterations=2"])
    trainer = Trainer(cfg, RunDir(tmp_path / "run"), Placement.of(cfg))
    before_reset = {}
    reset = trainer.task.reset

    def spy():  # the state loaded, before the envs' reset draws from the generators
        t = trainer
        before_reset.update(
            ppo=t.ppo.state_dict(), velocity=t.velocity.state_dict(), payload=t.payload.state_dict(),
            gate=t.gate.state_dict(), segment_log=t.task.segment_log.state_dict(),
            task_generator=t.task.generator.get_state(), torch_rng=torch.get_rng_state(),
        )  # fmt: skip
        return reset()

    monkeypatch.setattr(trainer.task, "reset", spy)
    torch.rand(3)  # torch's global stream moves on: only the load puts the saved state back
    trainer.load_state_dict(portable)
    got = before_reset
    assert (trainer.iteration, trainer.env_steps) == (portable["iteration"], portable["env_steps"])
    assert_same(got["ppo"]["model"], portable["ppo"]["model"], "ppo.model")
    assert_same(got["ppo"]["optimizer"]["state"], portable["ppo"]["optimizer"]["state"], "ppo.optimizer")
    assert got["ppo"]["lr"] == portable["ppo"]["lr"]
    assert_same(got["ppo"]["generator"], portable["ppo"]["generator"], "ppo.generator")
    assert_same(got["velocity"], portable["velocity"], "velocity")
    assert_same(got["payload"], portable["payload"], "payload")
    for key in ("thresholds", "histogram"):
        assert_same(got["gate"][key], portable["gate"][key], f"gate.{key}")
    assert_same(got["segment_log"], portable["task"]["segment_log"], "task.segment_log")
    assert_same(got["task_generator"], portable["task"]["generator"], "task.generator")
    assert_same(got["torch_rng"], portable["torch_rng"], "torch_rng")
    assert_same(trainer.episodes.state_dict(), portable["episode_window"], "episode_window")
    # What the portable file kept is the whole checkpoint's.
    for key in ("ppo", "velocity", "payload", "torch_rng", "episode_window", "iteration", "env_steps"):
        assert_same(portable[key], whole[key], key)
    # Every env starts afresh: a history of copies of its first observation, no sums of the
    # episodes and segments the whole checkpoint had under way.
    history = trainer.task.obs.history
    assert torch.equal(history, history[:, -1:].expand_as(history))
    saved_history = whole["task"]["history"]
    assert not torch.equal(saved_history, saved_history[:, -1:].expand_as(saved_history))
    assert trainer.task.stats.sums["ret"].eq(0).all() and whole["task"]["stats"]["ret"].ne(0).any()
    assert trainer.gate.sums.eq(0).all() and whole["gate"]["sums"].ne(0).any()


def test_the_newest_complete_checkpoint_beside_a_portable_one(carried, tmp_path, caplog):
    run = RunDir(copy_of(carried[0], tmp_path))  # latest.pt, iter_000002.pt and portable.pt at 2
    portable, original = run.checkpoint_path(PORTABLE), run.checkpoint_path(PORTABLE).read_bytes()
    assert find_checkpoint(run)[0].name == "latest.pt", "at the same iteration the whole one"
    flip(portable, [len(original) // 2])
    assert find_checkpoint(run)[0].name == "latest.pt"
    assert f"{PORTABLE}: damaged checkpoint" in caplog.text and "; not used" in caplog.text
    newer = read_checkpoint(run.checkpoint_path("latest"))  # whatever made it newer, it is
    newer = strip(newer) | {"iteration": 3}
    save_checkpoint(newer, portable)
    caplog.clear()
    path, ckpt = find_checkpoint(run)
    assert path == portable and ckpt["iteration"] == 3 and not caplog.text
    portable.write_bytes(original)
    for _, whole in [(None, run.checkpoint_path("latest")), *run.periodic_checkpoints()]:
        flip(whole, [100])
    path, ckpt = find_checkpoint(run)
    assert path == portable and ckpt["iteration"] == 2
    assert (
        f"latest.pt: damaged checkpoint (its bytes do not match the SHA-256 it was written with); using {PORTABLE} (iteration 2)"
        in caplog.text
    )


def _other_networks(ckpt):
    ckpt["fingerprint"]["algo.networks.actor_hidden"] = [64]
    ckpt["ppo"]["model"] = {k: torch.zeros(64, *v.shape[1:]) if k.startswith("actor.net.0") else v
                            for k, v in ckpt["ppo"]["model"].items()}  # fmt: skip


def _no_velocity(ckpt):
    del ckpt["velocity"]


def _damaged(path: pathlib.Path) -> None:
    flip(path, random.Random(2).sample(range(path.stat().st_size), 8))


@pytest.mark.parametrize(
    "edit, args, fragments",
    [
        (None, ["env.num_envs=12"], ["made with env.num_envs=6, the config has env.num_envs=12"]),
        (_other_networks, [], ["actor_hidden=[64], the config has algo.networks.actor_hidden=[32]"]),
        (_no_velocity, [], ["not a whole portable checkpoint (no velocity)"]),
        (_damaged, [], [f"{PORTABLE}: damaged checkpoint"]),
    ],
)
def test_a_damaged_or_mismatched_portable_checkpoint_is_one_line(carried, tmp_path, edit, args, fragments):
    run = copy_of(carried[1], tmp_path)
    path = run / "checkpoints" / PORTABLE
    if edit is _damaged:
        _damaged(path)
    elif edit is not None:
        ckpt = read_checkpoint(path)
        edit(ckpt)
        save_checkpoint(ckpt, path)
    before = snapshot(run)
    proc = ahc("train", f"resume={run}", "train.iterations=4", *args, cwd=tmp_path, check=False)
    one_error_line(proc, *fragments)
    assert snapshot(run) == before, "a refused resume changed the run folder"


def test_portable_of_what_is_no_training_checkpoint_is_one_line(tmp_path, capsys):
    walker = pathlib.Path(
        shutil.copytree(pathlib.Path(__file__).parent / "data" / "walker", tmp_path / "walker")
    )
    err = one_line_error(capsys, "portable", str(walker))
    assert "latest.pt: not a whole training checkpoint (no env_steps" in err, err
    assert not (walker / "checkpoints" / PORTABLE).exists()
    assert "no such run folder" in one_line_error(capsys, "portable", str(tmp_path / "none"))
    assert "takes only checkpoint=" in one_line_error(capsys, "portable", str(walker), "env.num_envs=3")


def _tensor_shapes(tree, prefix=""):
    """{path: shape} of every tensor in a checkpoint tree."""
    if isinstance(tree, torch.Tensor):
        return {prefix: tuple(tree.shape)}
    items = (
        tree.items() if isinstance(tree, dict) else enumerate(tree) if isinstance(tree, list | tuple) else ()
    )
    out = {}
    for k, v in items:
        out.update(_tensor_shapes(v, f"{prefix}.{k}" if prefix else str(k)))
    return out


@pytest.mark.parametrize("backend", ["mujoco", "warp_network"])
def test_nothing_per_env_gets_into_the_portable_checkpoint(tmp_path, backend, keep_threads):
    """At two env counts the portable checkpoints hold the same tensors of the same shapes (the
    whole ones do not), so the file does not grow with env.num_envs; on sim=warp with the
    actuator network too, the study's configuration (its actuator state is per env)."""
    base, extra = TINY, []
    if backend == "warp_network":
        pytest.importorskip("mujoco_warp")
        if not NET.is_file():
            pytest.skip(f"no actuator network at {NET} (test data beside the checkout)")
        extra = ["sim=warp", "sim.device=cpu", "device=cpu", "actuator=network", f"actuator.path={NET}",
                 "sim.iterations=50", "sim.ls_iterations=50"]  # fmt: skip
        base = [o for o in TINY if not o.startswith("sim.threads=")]  # a sim=mujoco key
    shapes, whole = [], []
    for n in (6, 24):
        cfg = compose([*base, *extra, f"env.num_envs={n}"])
        trainer = Trainer(cfg, RunDir(tmp_path / str(n)), Placement.of(cfg))
        trainer.obs, trainer.priv = trainer.task.reset()
        state = trainer.state_dict()
        whole.append(_tensor_shapes(state))
        shapes.append(_tensor_shapes(strip(state)))
    assert shapes[0] == shapes[1], {
        k: (v, shapes[1].get(k)) for k, v in shapes[0].items() if shapes[1].get(k) != v
    }
    grew = {k.split(".")[0] for k, v in whole[0].items() if whole[1][k] != v}
    assert {"sim", "priv", "task", "gate"} <= grew, grew
