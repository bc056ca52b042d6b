"""algo.networks.align_inputs: the padded first layers compute the plain networks' function."""

import warnings

import pytest
import torch
from omegaconf import OmegaConf

from ahc.envs.observations import OBS_DIM, PRIVILEGED_KEYS
from ahc.eval.export import DeployPolicy
from ahc.rl.config import PpoCfg
from ahc.rl.networks import ActorCritic, AlignedLinear

OBS = 30 * OBS_DIM  # the task's 1590-number history
PRIV = len(PRIVILEGED_KEYS)


def _pair():
    """The same small networks over the task's input widths, plain and padded to multiples of 8."""
    cfg = OmegaConf.structured(PpoCfg)
    cfg.networks.actor_hidden, cfg.networks.critic_hidden, cfg.networks.adaptation_hidden = [64], [64], [32]
    torch.manual_seed(0)
    plain = ActorCritic(cfg, OBS, PRIV, 12)
    cfg.networks.align_inputs = 8
    aligned = ActorCritic(cfg, OBS, PRIV, 12)
    aligned.load_state_dict(plain.state_dict())  # same keys and shapes: checkpoints load either way
    return plain, aligned


def test_first_layers_pad_to_the_alignment_and_the_rest_stay_plain():
    _, aligned = _pair()
    assert [aligned.actor.net[0].pad, aligned.critic.net[0].pad, aligned.adaptation.net[0].pad] == [5, 5, 2]
    later = [m for net in (aligned.actor, aligned.critic, aligned.adaptation) for m in net.net[1:]]
    assert not any(isinstance(m, AlignedLinear) for m in later)


def test_outputs_and_gradients_equal_the_plain_networks():
    plain, aligned = _pair()
    gen = torch.Generator().manual_seed(1)
    h, p = torch.randn(256, OBS, generator=gen), torch.randn(256, PRIV, generator=gen)
    grads = []
    for ac in (plain, aligned):
        ac.zero_grad()
        z = ac.adaptation(h)
        loc, value = ac.actor(h, z), ac.critic(h, p)
        (loc.square().sum() + value.sum() + z.square().sum()).backward()
        named = {n: q.grad.clone() for n, q in ac.named_parameters() if q.grad is not None}
        grads.append((named, loc.detach(), value.detach()))
    (g0, loc0, v0), (g1, loc1, v1) = grads
    torch.testing.assert_close(loc1, loc0, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(v1, v0, rtol=1e-5, atol=1e-5)
    assert g0.keys() == g1.keys()
    for name in g0:
        torch.testing.assert_close(g1[name], g0[name], rtol=1e-4, atol=1e-5, msg=name)


def test_the_deployed_policy_is_plain_and_computes_the_same_actions():
    _, aligned = _pair()
    deploy = DeployPolicy(aligned).eval()
    assert not any(isinstance(m, AlignedLinear) for m in deploy.modules())
    h = torch.randn(4, OBS, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        torch.testing.assert_close(deploy(h), aligned.policy_inference()(h), rtol=1e-5, atol=1e-5)
    with warnings.catch_warnings():  # torch 2.13 deprecates TorchScript; `ahc export` still saves it
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.jit.script(deploy)


@pytest.mark.parametrize("align", [0, 1])
def test_no_alignment_builds_plain_linear_layers(align):
    cfg = OmegaConf.structured(PpoCfg)
    cfg.networks.align_inputs = align
    ac = ActorCritic(cfg, OBS, PRIV, 12)
    assert not any(isinstance(m, AlignedLinear) for m in ac.modules())


@pytest.mark.parametrize("align", [0, 8])
def test_the_policy_path_compiles_with_torchscript(align):
    """PolicyInference stays scriptable (the module's promise to export users), padded or not."""
    cfg = OmegaConf.structured(PpoCfg)
    cfg.networks.actor_hidden, cfg.networks.adaptation_hidden = [64], [32]
    cfg.networks.align_inputs = align
    policy = ActorCritic(cfg, OBS, PRIV, 12).policy_inference().eval()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        scripted = torch.jit.script(policy)
    h = torch.randn(3, OBS, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        torch.testing.assert_close(scripted(h), policy(h))


def test_unaligned_copies_keep_the_global_random_state():
    _, aligned = _pair()
    torch.manual_seed(5)
    before = torch.get_rng_state()
    DeployPolicy(aligned)
    assert torch.equal(torch.get_rng_state(), before)
