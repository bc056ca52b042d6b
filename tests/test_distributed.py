"""Data-parallel training on CPU with gloo and 2 processes (ahc.launch, ahc.distributed), and the GPU pinning
of local sweep jobs (ahc.sweep, hydra/launcher=joblib_gpu)."""

import os
import pathlib
import re
import socket
import subprocess
import sys
import textwrap

import pytest
import torch
import torch.multiprocessing as mp
from cli_helpers import TINY as BASE
from cli_helpers import only_run, rows
from cli_helpers import run_ahc as ahc

from ahc import distributed, launch, sweep
from ahc.placement import Placement, rank_seed
from ahc.rundir import RunDir, load_checkpoint

# 6 envs = 3 per rank; short command segments so that matchups finish (and ratings move) within
# the few iterations of a test.
TINY = [
    *BASE,
    "env.history=2",
    "env.resample_s=0.1",
    "train.checkpoint_every=2",
    "train.snapshot_every=1",
    "train.log_every=1",
]
ENV = {"OMP_NUM_THREADS": "1", "CUDA_VISIBLE_DEVICES": ""}
TIMING = {"steps_per_s", "collect_s", "curriculum_s", "learn_s"}


def torchrun(*args, cwd, nproc=2):
    env = {**os.environ, "PYTHONUNBUFFERED": "1", **ENV}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={nproc}"]
    proc = subprocess.run(
        [*cmd, "-m", "ahc.cli", "train", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600
    )
    if proc.returncode != 0:
        raise AssertionError(f"torchrun exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}")
    return proc


# --- the collectives, 2 gloo processes --------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# The curriculum's per-iteration counts that reduce_() sums over ranks (its checkpoint keys).
SUMMED = ("wins", "games", "sampled")
CURRICULUM_OVERRIDES = [
    "experiment=quick",
    "payload.advance.window=1",
    "payload.advance.win_rate=0.5",
    "payload.advance.epsilon=100",
]
# The Elo curriculum's: ratings from a window of two iterations' matchups.
ELO_OVERRIDES = [*CURRICULUM_OVERRIDES, "curriculum.update_every=2"]


def _collectives(rank: int, world: int, port: int, out: str) -> None:
    os.environ.update(
        MASTER_ADDR="127.0.0.1",
        MASTER_PORT=str(port),
        RANK=str(rank),
        WORLD_SIZE=str(world),
        LOCAL_RANK=str(rank),
    )
    torch.set_num_threads(1)
    from ahc.config import compose
    from ahc.curriculum.factory import build_curricula
    from ahc.envs.episode_stats import EpisodeStats
    from ahc.rl.normalizer import RunningNormalizer

    assert launch.init() and distributed.world_size() == world and distributed.rank() == rank
    res = {"place": Placement.of(compose(["experiment=quick", "env.num_envs=6", "seed=3"]))}
    g = torch.Generator().manual_seed(100 + rank)

    # Gradients (and an extra scalar) averaged; parameters made rank 0's first.
    torch.manual_seed(rank)
    lin = torch.nn.Linear(3, 2)
    distributed.broadcast_module_(lin)
    res["params"] = [p.detach().clone() for p in lin.parameters()]
    lin(torch.randn(4, 3, generator=g)).square().sum().backward()
    res["grad_local"] = [p.grad.clone() for p in lin.parameters()]
    (kl,) = distributed.average_gradients(list(lin.parameters()), torch.tensor(float(rank + 1)))
    res["grad"] = [p.grad.clone() for p in lin.parameters()]
    res["kl"] = kl

    # Moments, mean/std and a normaliser pooled over ranks (unequal batch sizes).
    x = torch.randn(5 + 3 * rank, 4, generator=g) * (rank + 1) + rank
    res["x"] = x
    res["mean_std"] = distributed.mean_std(x[:, 0])
    norm = RunningNormalizer(4, clip=5.0, eps=1e-2)
    norm.update(x)
    norm.update(x * 2)
    res["norm"] = {k: v.clone() for k, v in norm.state_dict().items()}

    # The curricula: different matchups and samples on each rank, then sync → update → step.
    cfg = compose(ELO_OVERRIDES)
    velocity, payload, _ = build_curricula(cfg, num_envs=0, device="cpu")
    velocity.generator.manual_seed(7 + rank)  # ranks draw apart (as the trainer seeds them)
    res["iterations"] = []
    for _ in range(3):
        cells, _ = velocity.sample(10)
        success = torch.rand(10, generator=g) < 0.9
        velocity.record(cells, success)
        local = {k: velocity.state_dict()[k] for k in (*SUMMED, "max_vx")}
        velocity.reduce_()
        synced = {k: velocity.state_dict()[k] for k in local}
        velocity.update()
        payload.step(velocity.summary(), velocity.last_batch())
        res["iterations"].append(
            {
                "cells": cells,
                "success": success,
                "local": local,
                "synced": synced,
                "ratings": velocity.ratings.clone(),
                "active": velocity.active.clone(),
                "stage": payload.stage,
                "fingerprint": torch.cat([velocity.fingerprint(), payload.fingerprint()]),
            }
        )

    # The gate's `follow` thresholds: each rank's tracked segments, one histogram over both.
    res["gate"] = []
    gate = _gate()
    for _ in range(3):
        means = _gate_means(torch.Generator().manual_seed(50 + rank + 10 * len(res["gate"])))
        gate.sums.copy_(means)
        gate.steps.fill_(1)
        gate.finish(torch.ones(gate.num_envs, dtype=torch.bool), total_mass=20.0)
        gate.reduce_()
        gate.update()
        res["gate"].append({"means": means, "thresholds": gate.thresholds.clone(), "fp": gate.fingerprint()})

    # The grid curriculum's per-call successes are summed too.
    grid, _, _ = build_curricula(
        compose([*CURRICULUM_OVERRIDES, "curriculum=grid"]), num_envs=0, device="cpu"
    )
    cells = torch.randint(0, grid.grid.n_cells, (10,), generator=g)
    grid.record(cells, torch.rand(10, generator=g) < 0.7)
    keys = (*SUMMED, "success_calls")
    res["grid_local"] = {k: grid.state_dict()[k] for k in keys}
    grid.reduce_()
    res["grid_synced"] = {k: grid.state_dict()[k] for k in keys}

    # Episode totals summed; a flag raised on one rank seen on all; divergence detected.
    stats = EpisodeStats(2, torch.device("cpu"), terms=["a"])
    stats.totals["episodes"] += rank + 1
    stats.totals["terms"] += torch.tensor([rank + 0.25])
    stats.step_sums["steps"] += 10.0 * (rank + 1)
    stats.step_sums["power"] += 0.5
    stats.reduce_()
    res["stats"] = {k: v.tolist() for k, v in {**stats.totals, **stats.step_sums}.items()}
    res["any"] = distributed.any_rank(rank == 1)
    distributed.check_same(torch.tensor([1.0, 2.0], dtype=torch.float64), "equal values")
    try:
        distributed.check_same(torch.tensor([float(rank)], dtype=torch.float64), "rank ids")
        res["diverged_detected"] = False
    except RuntimeError:
        res["diverged_detected"] = True
    torch.save(res, pathlib.Path(out) / f"rank{rank}.pt")
    launch.destroy()


def _gate():
    from ahc.config import compose
    from ahc.curriculum.factory import build_gate

    return build_gate(compose(["experiment=quick", "gate.follow.min_segments=5"]), num_envs=24, device="cpu")


def _gate_means(g: torch.Generator) -> torch.Tensor:
    """24 tracked segments at 0.1–3.5 m/s with random power."""
    from ahc.curriculum.gate import SIGNALS

    means = torch.zeros(24, len(SIGNALS), dtype=torch.float64)
    means[:, :2] = 0.95
    means[:, 4] = 0.1 + 3.4 * torch.rand(24, generator=g, dtype=torch.float64)
    means[:, 3] = 20 * 9.81 * (0.2 + 0.3 * means[:, 4]) * (0.7 + 0.6 * torch.rand(24, generator=g))
    return means


@pytest.fixture(scope="module")
def collectives(tmp_path_factory):
    out = tmp_path_factory.mktemp("collectives")
    mp.spawn(_collectives, args=(2, _free_port(), str(out)), nprocs=2, join=True)
    return [torch.load(out / f"rank{r}.pt", weights_only=False) for r in range(2)]


def test_gradients_averaged_in_place(collectives):
    r0, r1 = collectives
    for a, b in zip(r0["params"], r1["params"], strict=True):
        assert torch.equal(a, b), "rank 0's initialisation is broadcast"
    for g0, g1, l0, l1 in zip(r0["grad"], r1["grad"], r0["grad_local"], r1["grad_local"], strict=True):
        assert not torch.allclose(l0, l1), "the ranks' batches differ"
        assert torch.equal(g0, g1)
        torch.testing.assert_close(g0, (l0 + l1) / 2)
    assert float(r0["kl"]) == float(r1["kl"]) == pytest.approx(1.5)


def test_moments_pooled_over_ranks(collectives):
    r0, r1 = collectives
    both = torch.cat([r0["x"], r1["x"]])
    for r in (r0, r1):
        mean, std = r["mean_std"]
        assert float(mean) == pytest.approx(float(both[:, 0].mean()), rel=1e-5)
        assert float(std) == pytest.approx(float(both[:, 0].std()), rel=1e-5)
    from ahc.rl.normalizer import RunningNormalizer

    ref = RunningNormalizer(4, clip=5.0, eps=1e-2)
    ref.update(both)
    ref.update(both * 2)
    for k, v in ref.state_dict().items():
        assert torch.equal(r0["norm"][k], r1["norm"][k]), k
        torch.testing.assert_close(r0["norm"][k], v, rtol=1e-6, atol=1e-9)


def test_curriculum_counts_summed_and_states_identical(collectives):
    r0, r1 = collectives
    from ahc.config import compose
    from ahc.curriculum.factory import build_curricula

    # The reference: one curriculum that saw both ranks' matchups and samples.
    velocity, payload, _ = build_curricula(compose(ELO_OVERRIDES), num_envs=0, device="cpu")
    for i0, i1 in zip(r0["iterations"], r1["iterations"], strict=True):
        for k in SUMMED:
            assert torch.equal(i0["synced"][k], i0["local"][k] + i1["local"][k]), k
            assert torch.equal(i1["synced"][k], i0["synced"][k]), k
        vmax = torch.maximum(i0["local"]["max_vx"], i1["local"]["max_vx"])
        assert torch.equal(i0["synced"]["max_vx"], vmax) and torch.equal(i1["synced"]["max_vx"], vmax)
        assert torch.equal(i0["ratings"], i1["ratings"]) and torch.equal(i0["active"], i1["active"])
        assert i0["stage"] == i1["stage"] and torch.equal(i0["fingerprint"], i1["fingerprint"])
        for i in (i0, i1):
            velocity.record(i["cells"], i["success"])
        velocity.load_state_dict(
            {**velocity.state_dict(), "sampled": i0["synced"]["sampled"], "max_vx": vmax}
        )
        velocity.update()
        payload.step(velocity.summary(), velocity.last_batch())
        torch.testing.assert_close(i0["ratings"], velocity.ratings, rtol=0, atol=1e-9)
        assert torch.equal(i0["active"], velocity.active) and i0["stage"] == payload.stage
    assert not torch.all(velocity.ratings == velocity.ratings[0]), "the ratings moved"
    assert payload.stage > 1, "the payload stage advanced (together on both ranks)"


def test_gate_thresholds_follow_both_ranks_segments(collectives):
    r0, r1 = collectives
    ref = _gate()
    for i0, i1 in zip(r0["gate"], r1["gate"], strict=True):
        assert torch.equal(i0["thresholds"], i1["thresholds"]) and torch.equal(i0["fp"], i1["fp"])
        for means in (i0["means"], i1["means"]):
            ref.sums.copy_(means)
            ref.steps.fill_(1)
            ref.finish(torch.ones(ref.num_envs, dtype=torch.bool), total_mass=20.0)
        ref.update()
        torch.testing.assert_close(i0["thresholds"], ref.thresholds, rtol=0, atol=1e-12)
    assert (r0["gate"][-1]["thresholds"] > 0).any(), "a band filled and got a threshold"


def test_grid_success_calls_summed(collectives):
    r0, r1 = collectives
    assert r0["grid_local"]["success_calls"].sum() > 0
    for k, synced in r0["grid_synced"].items():
        assert torch.equal(synced, r0["grid_local"][k] + r1["grid_local"][k]), k
        assert torch.equal(r1["grid_synced"][k], synced), k


def test_episode_stats_flags_and_divergence(collectives):
    for r in collectives:
        assert r["stats"]["episodes"] == 3.0 and r["stats"]["terms"] == [1.5]
        assert r["stats"]["steps"] == 30.0 and r["stats"]["power"] == 1.0
        assert r["stats"]["falls"] == 0.0
        assert r["any"] is True
        assert r["diverged_detected"] is True


def test_rank_seeds():
    seeds = [rank_seed(0, r) for r in range(4)]
    assert seeds[0] == 0 and len(set(seeds)) == 4
    assert rank_seed(1, 0) not in seeds, "seed 1 rank 0 is not seed 0 rank 1"


def test_each_rank_has_its_own_placement(collectives):
    for r, res in enumerate(collectives):
        assert res["place"] == Placement(torch.device("cpu"), rank_seed(3, r), 3, rank=r, world=2)


# --- `ahc train` as 2 ranks ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def two_ranks(tmp_path_factory):
    """4 iterations under torchrun with 2 gloo ranks: the reference of the resume test."""
    root = tmp_path_factory.mktemp("two_ranks")
    proc = torchrun(*TINY, "train.iterations=4", f"run_root={root}", cwd=root)
    return only_run(root), proc


def test_a_finished_rank_exits_zero_with_its_output_flushed():
    """exit_rank skips the C++ teardown (os._exit) but not the buffered output: piped stdout is
    block-buffered, so an unflushed os._exit would lose both lines."""
    code = (
        "import logging, sys; from ahc import launch; "
        "logging.basicConfig(stream=sys.stderr, format='%(message)s'); "
        "print('a line'); sys.stdout.write('no newline'); logging.getLogger('x').warning('logged'); "
        "launch.exit_rank(); print('after')"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "a line\nno newline"
    assert proc.stderr.strip() == "logged"


def test_two_ranks_write_one_run_folder(two_ranks):
    run, proc = two_ranks
    assert sorted(p.name for p in run.iterdir()) == [
        ".hydra",
        "checkpoints",
        "curriculum",
        "metrics.csv",
        "policy.pt",
        "segments.pt",
        "tb",
        "train.log",
    ]
    r = rows(run)
    assert [int(x["iteration"]) for x in r] == [1, 2, 3, 4]
    # Global counts: 6 envs (3 per rank) × 8 steps per iteration.
    assert [int(x["env_steps"]) for x in r] == [48, 96, 144, 192]
    assert sum(float(x["matchups"]) for x in r) > 0
    log = (run / "train.log").read_text()
    assert log.count("train 4/4") == 1, "one rank logs the run"
    assert len(list((run / "tb").iterdir())) == 1
    assert "Traceback" not in proc.stderr


def test_two_ranks_hold_identical_curricula_and_networks(two_ranks):
    run, _ = two_ranks
    ckpt = load_checkpoint(RunDir(run))
    assert ckpt["world_size"] == 2 and len(ckpt["ranks"]) == 1
    other = ckpt["ranks"][0]
    v0, v1 = ckpt["velocity"], other["velocity"]
    for key in ("ratings", "active", "last_wins", "last_games", "last_sampled", "sampled_total", "max_vx"):
        assert torch.equal(v0[key], v1[key]), key
    assert v0["iteration"] == v1["iteration"] == 4
    assert (v0["last_games"].sum() > 0) or (v0["sampled_total"].sum() > 0)
    assert not torch.all(v0["ratings"] == v0["ratings"][0]), "ratings moved: the check compares something"
    p0, p1 = ckpt["payload"], other["payload"]
    assert p0["stage"] == p1["stage"] and p0["win_history"] == p1["win_history"]
    assert p0["vmax_history"] == p1["vmax_history"]
    # Networks and normalisers: rank 1's fingerprint equals rank 0's.
    assert torch.equal(ckpt["shared_fingerprint"], other["shared_fingerprint"])
    # ... while each rank has its own envs and random streams.
    assert not torch.equal(v0["generator"]["state"], v1["generator"]["state"])
    assert not torch.equal(ckpt["task"]["generator"], other["task"]["generator"])
    assert not torch.equal(ckpt["ppo"]["generator"]["state"], other["ppo_generator"]["state"])
    assert ckpt["task"]["history"].shape[0] == other["task"]["history"].shape[0] == 3


def test_two_ranks_resume_continues_exactly(two_ranks, tmp_path):
    straight, _ = two_ranks
    # distributed=true starts the 2 ranks itself; resume= starts them again (the checkpoint says 2).
    ahc("train", *TINY, "distributed=true", "nproc_per_node=2", "train.iterations=2", f"run_root={tmp_path}",
        cwd=tmp_path, env=ENV)  # fmt: skip
    run = only_run(tmp_path)
    assert load_checkpoint(RunDir(run))["iteration"] == 2
    ahc("train", f"resume={run}", "train.iterations=4", cwd=tmp_path, env=ENV)
    assert only_run(tmp_path) == run
    a, b = rows(run), rows(straight)
    assert [r["iteration"] for r in a] == [r["iteration"] for r in b] == ["1", "2", "3", "4"]
    for ra, rb in zip(a, b, strict=True):
        for k in ra:
            if k not in TIMING:
                x, y = float(ra[k]), float(rb[k])
                assert (x != x and y != y) or x == pytest.approx(y, rel=1e-5, abs=1e-6), (ra["iteration"], k)
    ckpt = load_checkpoint(RunDir(run))
    assert ckpt["world_size"] == 2 and torch.equal(
        ckpt["shared_fingerprint"], ckpt["ranks"][0]["shared_fingerprint"]
    )


@pytest.mark.parametrize(
    "args, message",
    [
        (["distributed=true", "nproc_per_node=4"], "env.num_envs=6: not divisible by the 4 ranks"),
        (["distributed=maybe"], "distributed='maybe': must be true or false"),
        (["nproc_per_node=0"], "nproc_per_node=0"),
        (["distributed=true"], "nproc_per_node=auto counts CUDA devices and sees none"),
    ],
)
def test_bad_distributed_input_is_one_line(tmp_path, args, message):
    proc = ahc("train", *TINY, *args, f"run_root={tmp_path}", cwd=tmp_path, env=ENV, check=False)
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], proc.stderr
    assert not any(tmp_path.iterdir()), "no run folder for bad input"


def test_ranks_are_not_started_from_a_slurm_step_of_several_tasks(monkeypatch):
    from ahc.config import compose
    from ahc.errors import ConfigError

    cfg = compose([*TINY, "distributed=true", "nproc_per_node=2"])
    assert launch.spawns(cfg) and launch.check_spawn(cfg) == 2
    monkeypatch.setenv("SLURM_NTASKS", "2")
    monkeypatch.setenv("SLURM_STEP_ID", "0")
    with pytest.raises(ConfigError, match="one task per node"):
        launch.check_spawn(cfg)


# --- GPU pinning of sweep jobs ---------------------------------------------------------------------

HOLDER = textwrap.dedent(
    """
    import os, sys
    from ahc import sweep
    try:
        print(sweep.pin(sys.argv[1], [["3"], ["5"]]), flush=True)
    except RuntimeError as exc:
        print("full:", exc, flush=True)
        sys.exit(0)
    sys.stdin.readline()  # hold the slot until told to exit
    print(os.environ["CUDA_VISIBLE_DEVICES"], flush=True)
    """
)


def test_each_concurrent_worker_gets_its_own_gpu(tmp_path):
    def start():
        return subprocess.Popen(
            [sys.executable, "-c", HOLDER, str(tmp_path)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )

    a, b = start(), start()
    ga, gb = a.stdout.readline().strip(), b.stdout.readline().strip()
    assert {ga, gb} == {"3", "5"}, (ga, gb)
    c = start()
    assert c.stdout.readline().startswith("full:"), "a third concurrent worker finds no free slot"
    c.wait(timeout=60)
    out_a, _ = a.communicate("\n", timeout=60)
    assert out_a.strip() == ga, "the variable stays set for the worker's later jobs"
    d = start()
    assert d.stdout.readline().strip() == ga, "a finished worker's slot is free again"
    d.communicate("\n", timeout=60)
    b.communicate("\n", timeout=60)


def test_slots_of_several_gpus():
    assert sweep.slot_gpus(["0", "1", "2", "3", "4"], 2) == [["0", "1"], ["2", "3"]]
    assert sweep.gpu_slots([4, 6, 7], 1) == 3
    with pytest.raises(Exception, match="no job can run"):
        sweep.slot_gpus(["0"], 2)


def test_several_jobs_share_a_gpu():
    # Half a GPU each: two slots per GPU, the first jobs on different GPUs.
    assert sweep.slot_gpus(["0", "1"], 0.5) == [["0"], ["1"], ["0"], ["1"]]
    assert sweep.gpu_slots(["3"], "0.33") == 3
    for bad in (0.4, 1.5, 0, -1, "x"):
        with pytest.raises(Exception, match="share of one GPU"):
            sweep.slot_gpus(["0"], bad)


def test_joblib_gpu_sweep_pins_each_worker(tmp_path):
    ahc("train", "-m", "hydra/launcher=joblib_gpu", "hydra.callbacks.pin_gpus.gpus=[3,5]", "seed=0,1,2",
        *TINY, "train.iterations=1", f"hydra.sweep.dir={tmp_path / 'sweep'}", "hydra.sweep.subdir=${hydra.job.num}", cwd=tmp_path, env=ENV)  # fmt: skip
    jobs = sorted(d for d in (tmp_path / "sweep").iterdir() if d.is_dir() and (d / ".hydra").is_dir())
    assert len(jobs) == 3
    seen = {}
    for job in jobs:
        assert (job / "metrics.csv").is_file()
        m = re.search(r"CUDA_VISIBLE_DEVICES=(\S+) \(worker pid (\d+)\)", (job / "train.log").read_text())
        assert m, job
        gpu, pid = m.group(1), int(m.group(2))
        assert seen.setdefault(pid, gpu) == gpu, "a worker keeps its GPU"
    assert sorted(seen.values()) == ["3", "5"], "two workers, two GPUs"


def test_joblib_gpu_without_gpus_is_one_line(tmp_path):
    proc = ahc("train", "-m", "hydra/launcher=joblib_gpu", "seed=0,1", *TINY, f"run_root={tmp_path}",
               cwd=tmp_path, env=ENV, check=False)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "0 GPU(s) visible" in lines[0], proc.stderr
