"""GAE with terminations and time-outs, the rsl_rl KL-adaptive lr rule and the Gaussian KL."""

import pytest
import torch
from omegaconf import OmegaConf

from ahc.rl.ppo import adapt_lr, gaussian_kl
from ahc.rl.storage import gae

GAMMA, LAM = 0.9, 0.8


def _hand_gae(reward, value, last_value, terminated, truncated, boot):
    """Per-env backward recursion written out case by case (the reference)."""
    T, N = reward.shape
    adv = torch.zeros(T, N, dtype=torch.float64)
    for n in range(N):
        running = 0.0
        for t in reversed(range(T)):
            v_next = last_value[n] if t == T - 1 else value[t + 1, n]
            if terminated[t, n]:
                delta = reward[t, n] - value[t, n]  # a fall: no future
                running = delta
            elif truncated[t, n]:
                delta = reward[t, n] + GAMMA * boot[t, n] - value[t, n]  # time-out: bootstrap
                running = delta
            else:
                delta = reward[t, n] + GAMMA * v_next - value[t, n]
                running = delta + GAMMA * LAM * running
            adv[t, n] = running
    return adv


def _example():
    reward = torch.tensor([[1.0, 0.5, 2.0], [0.0, 1.0, -1.0], [2.0, 0.5, 0.3], [1.0, 1.5, 0.7]])
    value = torch.tensor([[0.5, 1.0, 0.2], [1.5, -0.5, 0.4], [0.3, 0.8, 1.1], [0.9, 0.1, -0.3]])
    last_value = torch.tensor([2.0, -1.0, 0.6])
    terminated = torch.zeros(4, 3, dtype=torch.bool)
    truncated = torch.zeros(4, 3, dtype=torch.bool)
    terminated[1, 0] = True  # env 0 falls at t=1
    truncated[2, 1] = True  # env 1 times out at t=2
    terminated[3, 2] = truncated[3, 2] = True  # env 2: both at once → a termination wins
    boot = torch.tensor([[9.0, 9.0, 9.0], [9.0, 9.0, 9.0], [9.0, 4.0, 9.0], [9.0, 9.0, 9.0]])
    return reward, value, last_value, terminated, truncated, boot


def test_gae_matches_hand_recursion_with_terminations_and_timeouts():
    args = _example()
    adv, target = gae(*args, GAMMA, LAM)
    ref = _hand_gae(*args)
    torch.testing.assert_close(adv.double(), ref, rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(target, adv + args[1])
    reward, value, last_value = args[:3]
    # Spot checks by hand: a termination is r − V; a time-out bootstraps from its own value (4.0),
    # not from the next episode's first state.
    assert adv[1, 0].item() == pytest.approx(0.0 - 1.5)
    assert adv[2, 1].item() == pytest.approx(0.5 + GAMMA * 4.0 - 0.8)
    assert adv[3, 2].item() == pytest.approx(0.7 - (-0.3))
    # The last step of an ongoing episode bootstraps from last_value.
    assert adv[3, 0].item() == pytest.approx(1.0 + GAMMA * 2.0 - 0.9)


def test_truncation_without_final_obs_equals_rsl_rl_reward_bootstrap():
    """With V(s_t) as bootstrap, GAE equals rsl_rl's: r += γ·V(s_t) on time-outs, then a done."""
    reward, value, last_value, terminated, truncated, _ = _example()
    adv, _ = gae(reward, value, last_value, terminated, truncated, value, GAMMA, LAM)
    r = reward + GAMMA * value * (truncated & ~terminated)
    done = terminated | truncated
    T = reward.shape[0]
    ref = torch.zeros_like(reward)
    running = torch.zeros(reward.shape[1])
    for t in reversed(range(T)):  # rsl_rl RolloutStorage.compute_returns
        v_next = last_value if t == T - 1 else value[t + 1]
        delta = r[t] + GAMMA * v_next * (~done[t]) - value[t]
        running = delta + GAMMA * LAM * (~done[t]) * running
        ref[t] = running
    torch.testing.assert_close(adv, ref)


CFG = OmegaConf.create(
    {"desired_kl": 0.01, "kl_high": 2.0, "kl_low": 0.5, "lr_factor": 1.5, "lr_min": 1e-5, "lr_max": 1e-2}
)


@pytest.mark.parametrize(
    ("lr", "kl", "expected"),
    [
        (1e-3, 0.03, 1e-3 / 1.5),  # kl > 2·target: lower
        (1e-3, 0.0201, 1e-3 / 1.5),
        (1e-3, 0.02, 1e-3),  # the dead band [target/2, 2·target] keeps lr
        (1e-3, 0.01, 1e-3),
        (1e-3, 0.005, 1e-3),
        (1e-3, 0.004, 1.5e-3),  # 0 < kl < target/2: raise
        (1e-3, 0.0, 1e-3),  # kl = 0 (an unchanged policy) is not evidence for a larger step
        (1.2e-5, 1.0, 1e-5),  # floored at lr_min
        (9e-3, 1e-4, 1e-2),  # capped at lr_max
    ],
)
def test_kl_adaptive_lr_rule(lr, kl, expected):
    out = adapt_lr(torch.tensor(lr, dtype=torch.float64), torch.tensor(kl, dtype=torch.float64), CFG)
    assert out.item() == pytest.approx(expected, rel=1e-12)


def test_gaussian_kl_matches_torch_distributions():
    gen = torch.Generator().manual_seed(0)
    loc_a, loc_b = torch.randn(6, 4, generator=gen), torch.randn(6, 4, generator=gen)
    std_a, std_b = torch.rand(4, generator=gen) + 0.2, torch.rand(4, generator=gen) + 0.2
    ref = torch.distributions.kl_divergence(
        torch.distributions.Independent(torch.distributions.Normal(loc_a, std_a.expand(6, 4)), 1),
        torch.distributions.Independent(torch.distributions.Normal(loc_b, std_b.expand(6, 4)), 1),
    )
    torch.testing.assert_close(gaussian_kl(loc_a, std_a, loc_b, std_b), ref)
    assert gaussian_kl(loc_a, std_a, loc_a, std_a).abs().max().item() < 1e-6
