"""The GPU benchmark scripts on Warp's CPU device: a column or a profile that crashes fails here,
on every landing, not first on a GPU (sim_gpu.py's train column did, unseen for a session)."""

import json
import pathlib

import pytest
import torch
from bench_helpers import load_benchmark

pytest.importorskip("mujoco_warp")

# The solver settings of tests/test_sim_warp.py: its compiled Warp kernels serve these runs too.
SOLVER = ["sim.iterations=50", "sim.ls_iterations=50"]
NET = pathlib.Path(__file__).resolve().parents[2] / "shared" / "actuator_nets" / "unitree_go1.pt"


@pytest.fixture
def keep_threads():
    """sim_gpu.py sets torch's thread count as the trainer does; the tests after it keep theirs."""
    n = torch.get_num_threads()
    yield
    torch.set_num_threads(n)


def test_sim_gpu_columns_run_and_training_has_a_late_half(tmp_path, capsys, keep_threads):
    sim_gpu = load_benchmark("sim_gpu")
    argv = ["--device", "cpu", "--n", "4", "--seconds", "0.3", "--train-seconds", "4", "--raw-iterations", "",
            "--columns", "raw,sim,task,train", "--json", str(tmp_path / "gpu.json"), *SOLVER]  # fmt: skip
    row = sim_gpu.main(argv)["rows"][0]
    for column in ("raw", "sim", "task", "train"):
        assert "error" not in row[column], row[column].get("traceback")
        assert row[column]["env_steps_per_s"] > 0, column
    train = row["train"]
    assert 1 <= train["late_iterations"] <= train["iterations"]
    assert train["late_env_steps_per_s"] > 0
    assert train["collect_s"] > 0 and train["learn_s"] > 0
    assert "train/raw" in capsys.readouterr().out
    assert (tmp_path / "gpu.json").exists()


def test_sim_gpu_times_the_actuator_kernels_alone(keep_threads):
    """The act column: dc_motor's law launched decimation times a control step with no physics;
    ideal_pd has no kernels of its own and is skipped, not timed as zero."""
    sim_gpu = load_benchmark("sim_gpu")
    argv = [
        "--device",
        "cpu",
        "--n",
        "4",
        "--seconds",
        "0.2",
        "--raw-iterations",
        "",
        "--columns",
        "act",
        *SOLVER,
    ]
    row = sim_gpu.main([*argv, "actuator=dc_motor"])["rows"][0]
    assert "error" not in row["act"], row["act"].get("traceback")
    assert row["act"]["ms_per_step"] > 0 and row["act"]["actuator"] == "dc_motor"
    assert "skipped" in sim_gpu.main(argv)["rows"][0]["act"]


@pytest.mark.skipif(not NET.is_file(), reason=f"no actuator network at {NET} (test data beside the checkout)")
def test_sim_gpu_takes_several_counts_and_keeps_each_as_it_finishes(tmp_path, capsys, keep_threads):
    """envcount.sh's form (--n A B ...): one row per count, the table and the JSON rewritten after
    each, so a run stopped by its deadline keeps what it finished; the act column times the fused
    network's kernel (actuators.sh's network_fused row). No peak memory on a CPU."""
    sim_gpu = load_benchmark("sim_gpu")
    out = tmp_path / "counts.json"
    argv = ["--device", "cpu", "--n", "2", "3", "--seconds", "0.2", "--raw-iterations", "", "--columns", "act",
            "--json", str(out), *SOLVER, "actuator=network", f"actuator.path={NET}", "actuator.fused=true"]  # fmt: skip
    rows = sim_gpu.main(argv)["rows"]
    assert [r["n"] for r in rows] == [2, 3]
    for r in rows:
        assert "error" not in r["act"], r["act"].get("traceback")
        assert r["act"]["ms_per_step"] > 0 and r["act"]["actuator"] == "network"
        assert "peak_gpu_bytes" not in r["act"]
    printed = capsys.readouterr().out
    assert printed.count("MuJoCo Warp on") == 2 and "train GiB" in printed
    assert [r["n"] for r in json.loads(out.read_text())["rows"]] == [2, 3]


def test_profile_step_puts_the_ops_on_ahc_lines(capsys):
    profile_step = load_benchmark("profile_step")
    profile_step.main(["--device", "cpu", "--n", "4", "--steps", "2", "--top", "5", *SOLVER])
    out = capsys.readouterr().out
    by_file = out.split("per source file")[1]
    for source in ("envs/task.py", "envs/rewards.py", "envs/sim/warp_gpu.py", "rl/networks.py"):
        assert source in by_file, source


def test_det_sim_finds_two_cpu_sims_identical(capsys):
    """On Warp's CPU device two sims built alike step identically, with determinism on or off; the
    script that asks the same of a GPU must say so (its GPU answer is in docs/benchmarks.md)."""
    det_sim = load_benchmark("device/det_sim")
    rows = det_sim.main(["--device", "cpu", "--n", "4", "--steps", "6", *SOLVER])
    assert [r["deterministic"] for r in rows] == [False, True]
    assert all(r["first_differing_step"] is None and r["final_gap"] == 0 for r in rows)
    assert "first differing step None" in capsys.readouterr().out
