"""benchmarks/matmul_align.py times the first layers that training builds, as-is and padded."""

import pytest
from bench_helpers import load_benchmark
from omegaconf import OmegaConf

from ahc.envs.observations import OBS_DIM, PRIVILEGED_KEYS
from ahc.envs.task_config import EnvCfg
from ahc.rl.config import PpoCfg
from ahc.rl.networks import ActorCritic

matmul_align = load_benchmark("matmul_align")


def test_first_layers_are_the_shipped_networks():
    algo = OmegaConf.structured(PpoCfg)
    history = EnvCfg().history
    ac = ActorCritic(algo, history * OBS_DIM, len(PRIVILEGED_KEYS), 12)
    built: dict[tuple[int, int], list[str]] = {}
    for name in ("actor", "critic", "adaptation"):
        first = getattr(ac, name).net[0]
        built.setdefault((first.in_features, first.out_features), []).append(name)
    assert matmul_align.first_layers() == built


@pytest.mark.parametrize(
    ("width", "align", "want"), [(1595, 8, 1600), (1590, 8, 1592), (1600, 8, 1600), (5, 4, 8)]
)
def test_padded_rounds_up_to_the_alignment(width, align, want):
    assert matmul_align.padded(width, align) == want


def test_cpu_run_pairs_each_layer_with_its_padded_width(capsys):
    results = matmul_align.main(["--device", "cpu", "--num-envs", "8", "--repeats", "1"])
    assert [r["width"] for r in results] == [1595, 1600, 1590, 1592]
    assert all(r["rows"] == 8 * 24 // 4 and r["forward_ms"] > 0 and r["wgrad_ms"] > 0 for r in results)
    out = capsys.readouterr().out
    assert "actor+critic fp32: 1595 → 1600 inputs" in out and "first layers over one update (fp32)" in out


def test_bad_arguments_exit_with_an_error():
    with pytest.raises(SystemExit, match="error: --num-envs"):
        matmul_align.main(["--device", "cpu", "--num-envs", "0"])
