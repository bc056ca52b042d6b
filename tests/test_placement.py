"""The placement record of a training process: device, seeds and the split of the envs."""

import pytest
import torch

from ahc.config import compose
from ahc.errors import ConfigError
from ahc.placement import Placement, envs_per_rank, rank_seed, resolve_device, stream_seed


def test_one_process_keeps_the_config_seed_and_every_env():
    place = Placement.of(compose(["experiment=quick", "env.num_envs=6", "seed=4"]))
    assert (place.rank, place.world, place.main, place.num_envs, place.seed) == (0, 1, True, 6, 4)
    assert place.device == torch.device("cpu"), "sim=mujoco trains on the CPU"
    assert place.stream_seed(1) == stream_seed(4, 1)
    again = place.reseeded(9)
    assert again.seed == rank_seed(9, 0) == 9 and again.num_envs == 6 and place.seed == 4


def test_envs_split_over_the_ranks():
    assert envs_per_rank(6, 1) == 6 and envs_per_rank(6, 3) == 2
    with pytest.raises(ConfigError, match="env.num_envs=6: not divisible by the 4 ranks"):
        envs_per_rank(6, 4)


def test_auto_device():
    cuda = torch.cuda.is_available()
    mujoco, warp = compose().sim, compose(["sim=warp"]).sim
    assert resolve_device("auto", mujoco) == torch.device("cpu"), "MuJoCo's envs stay on the CPU"
    assert resolve_device(None).type == ("cuda" if cuda else "cpu")
    assert resolve_device("cpu", mujoco, local_rank=1) == torch.device("cpu")
    assert resolve_device("cuda", mujoco, local_rank=1) == torch.device("cuda", 1), "a rank's own GPU"
    if not cuda:
        with pytest.raises(ConfigError, match="CUDA is not available"):
            resolve_device("auto", warp)
