"""The algo group (ahc.rl.config.PpoCfg): the shipped config passes; each bad value is one clear line."""

import pytest
from omegaconf import OmegaConf

from ahc.config import compose
from ahc.errors import ConfigError
from ahc.rl.config import ACTIVATIONS, PpoCfg, check_ppo
from ahc.rl.networks import ACTIVATIONS as NETWORK_ACTIVATIONS


def _cfg(**changes):
    """The shipped algo group as a plain mapping (as a program or a test builds one), changed."""
    cfg = OmegaConf.create({"algo": OmegaConf.to_container(OmegaConf.structured(PpoCfg))})
    for key, value in changes.items():
        OmegaConf.update(cfg, f"algo.{key}", value, force_add=True)
    return cfg


def test_shipped_algo_config_is_valid():
    check_ppo(_cfg())
    check_ppo(compose(["experiment=quick"]))


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("clip_param", 0.0, "algo.clip_param=0: must be in (0, 1)"),
        ("clip_param", 1.0, "algo.clip_param=1: must be in (0, 1)"),
        ("gamma", 0.0, "algo.gamma=0: must be in (0, 1]"),
        ("gamma", 1.01, "algo.gamma=1.01: must be in (0, 1]"),
        ("lam", -0.1, "algo.lam=-0.1: must be in [0, 1]"),
        ("num_epochs", 0, "algo.num_epochs=0: must be a positive integer"),
        ("num_minibatches", 2.5, "algo.num_minibatches=2.5: expected an integer"),
        ("num_steps", -24, "algo.num_steps=-24: must be a positive integer"),
        ("entropy_coef", -0.01, "algo.entropy_coef=-0.01: must be >= 0"),
        ("value_loss_coef", 0.0, "algo.value_loss_coef=0: must be > 0"),
        ("max_grad_norm", 0.0, "algo.max_grad_norm=0: must be > 0"),
        ("learning_rate", 0.1, "algo.learning_rate=0.1: must be in [1e-05, 0.01]"),
        ("lr_min", 0.1, "must be lr_min <= lr_max"),
        ("lr_factor", 1.0, "algo.lr_factor=1: must be > 1"),
        ("kl_low", 3.0, "must be kl_low < kl_high"),
        ("desired_kl", 0.0, "algo.desired_kl=0: must be > 0"),
        ("schedule", "cosine", "algo.schedule='cosine': must be one of adaptive, fixed"),
        ("init_noise_std", 0.0, "algo.init_noise_std=0: must be > 0"),
        ("networks.actor_hidden", [], "algo.networks.actor_hidden"),
        ("networks.critic_hidden", [512, 0], "must be a non-empty list of positive integers"),
        ("networks.activation", "gelu", "algo.networks.activation='gelu': must be one of elu, relu, tanh"),
        ("networks.align_inputs", -8, "algo.networks.align_inputs=-8: must be an integer >= 0"),
        ("networks.align_inputs", 8.5, "algo.networks.align_inputs=8.5: expected an integer"),
        ("networks.align_inputs", 128, "algo.networks.align_inputs=128: at most 64"),
        ("adaptation.loss_coef", -1.0, "algo.adaptation.loss_coef=-1: must be >= 0"),
        ("normalization.clip", 0.0, "algo.normalization.clip=0: must be > 0"),
        ("normalization.enabled", "maybe", "algo.normalization.enabled='maybe': must be true or false"),
        ("amp", "fast", "algo.amp='fast': must be true or false"),
        ("cuda_graph", "always", "algo.cuda_graph='always': must be one of auto, true, false"),
        ("cuda_graph", 1, "algo.cuda_graph=1: expected bool or str"),
        ("matmul_precision", "low", "algo.matmul_precision='low': must be one of highest, high, medium"),
        ("name", "sac", "algo.name='sac': must be ppo"),
        ("nosuch", 1, "algo.nosuch: no such key"),
    ],
)
def test_out_of_range_value_is_one_line_config_error(key, value, message):
    with pytest.raises(ConfigError) as info:
        check_ppo(_cfg(**{key: value}))
    text = str(info.value)
    assert message in text and "\n" not in text


def test_missing_key_is_named():
    cfg = _cfg()
    del cfg.algo.gamma
    with pytest.raises(ConfigError, match="algo.gamma: missing"):
        check_ppo(cfg)
    cfg = _cfg()
    del cfg.algo.networks.activation
    with pytest.raises(ConfigError, match="algo.networks.activation: missing"):
        check_ppo(cfg)


def test_composed_config_validates_algo_overrides():
    listed = "algo" in compose(check=False)
    extra = [] if listed else ["+algo=ppo"]
    assert compose(extra).algo.name == "ppo"
    with pytest.raises(ConfigError, match="algo.clip_param=-0.2"):
        compose([*extra, "algo.clip_param=-0.2"])


def test_validator_and_networks_know_the_same_activations():
    assert set(ACTIVATIONS) == set(NETWORK_ACTIVATIONS)


def test_ppo_rejects_more_minibatches_than_samples():
    from ahc.rl.ppo import PPO

    algo = _cfg(num_minibatches=100, num_steps=4).algo
    with pytest.raises(ConfigError, match="num_minibatches=100"):
        PPO(algo, 6, 3, 2, 8)
