"""Actor, critic and adaptation module (paper §III-D and Fig 4; docs/design.md §8), and
:class:`PolicyInference`, the deployment path (history → action mean, plain tensors only, for
TorchScript / ONNX export)."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Protocol

import torch
import torch.nn.functional as F
from torch import nn

from ahc.rl.normalizer import RunningNormalizer

# Keyed by the names ahc.rl.config.ACTIVATIONS validates.
ACTIVATIONS = {"elu": nn.ELU, "relu": nn.ReLU, "tanh": nn.Tanh}


class AlignedLinear(nn.Linear):
    """``nn.Linear`` whose matmul runs over the input zero-padded to a multiple of ``align``.

    Its parameters, state dict and outputs are ``nn.Linear``'s (up to the matmul's rounding), so
    checkpoints load either way. Why: a float32 row of 1595 numbers is not 16-byte aligned,
    which tensor-core matmul kernels want (``algo.networks.align_inputs``, docs/benchmarks.md, "PPO update").
    ``forward`` takes the input as is or already padded (a caller that concatenates anyway
    appends the zeros there, one copy instead of two). Any other width is F.linear's error.
    """

    def __init__(self, in_features: int, out_features: int, align: int = 0):
        super().__init__(in_features, out_features)
        self.pad = -in_features % align if align > 1 else 0

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.pad:
            return F.linear(x, self.weight, self.bias)
        if x.shape[-1] == self.in_features:
            x = F.pad(x, [0, self.pad])
        return F.linear(x, F.pad(self.weight, [0, self.pad]), self.bias)

    def extra_repr(self) -> str:
        return f"{super().extra_repr()}, pad={self.pad}"


def unaligned(net: nn.Sequential) -> nn.Sequential:
    """A float32 CPU copy of ``net`` with each :class:`AlignedLinear` a plain ``nn.Linear`` of the
    same parameters: the function a deployed policy runs, without the padding."""
    layers = []
    for layer in net:
        if isinstance(layer, AlignedLinear):
            plain = torch.nn.utils.skip_init(nn.Linear, layer.in_features, layer.out_features)
            plain.load_state_dict(layer.state_dict())
            layer = plain
        layers.append(copy.deepcopy(layer))
    return nn.Sequential(*layers).cpu().float()


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int, activation: str, align: int = 0) -> nn.Sequential:
    """Linear–activation stack with a linear output layer; the first layer pads its input to a
    multiple of ``align`` (:class:`AlignedLinear`; 0 or 1: plain ``nn.Linear``)."""
    act = ACTIVATIONS[activation]
    layers: list[nn.Module] = []
    for i, width in enumerate(hidden):
        first = (
            AlignedLinear(in_dim, int(width), align)
            if i == 0 and align > 1
            else nn.Linear(in_dim, int(width))
        )
        layers += [first, act()]
        in_dim = int(width)
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


def _cat(parts: list[torch.Tensor], pad: int) -> torch.Tensor:
    """The first layer's input, with the ``pad`` zeros an :class:`AlignedLinear` wants appended
    (a list and an int, so that TorchScript compiles the callers)."""
    if pad:
        parts = parts + [parts[0].new_zeros(list(parts[0].shape[:-1]) + [pad])]
    return torch.cat(parts, dim=-1)


def _first_pad(net: nn.Sequential) -> int:
    return int(getattr(net[0], "pad", 0))


class Actor(nn.Module):
    """Gaussian policy head: ``forward(history_n, z_hat) -> mean``; ``std`` is state-independent."""

    def __init__(
        self,
        obs_dim: int,
        priv_dim: int,
        action_dim: int,
        hidden,
        activation,
        init_std: float,
        align: int = 0,
    ):
        super().__init__()
        self.net = mlp(obs_dim + priv_dim, hidden, action_dim, activation, align)
        self.pad = _first_pad(self.net)
        self.log_std = nn.Parameter(torch.full((action_dim,), float(init_std)).log())

    @property
    def std(self) -> torch.Tensor:
        return self.log_std.exp()

    def forward(self, history_n: torch.Tensor, z_hat: torch.Tensor) -> torch.Tensor:
        # float32 out whatever autocast did inside: log-probs and the KL are computed from it.
        return self.net(_cat([history_n, z_hat.to(history_n.dtype)], self.pad)).float()


class Critic(nn.Module):
    """``forward(history_n, priv_n) -> V`` of shape (..., 1) (TorchRL's ``state_value`` layout)."""

    def __init__(self, obs_dim: int, priv_dim: int, hidden, activation, align: int = 0):
        super().__init__()
        self.net = mlp(obs_dim + priv_dim, hidden, 1, activation, align)
        self.pad = _first_pad(self.net)

    def forward(self, history_n: torch.Tensor, priv_n: torch.Tensor) -> torch.Tensor:
        return self.net(_cat([history_n, priv_n], self.pad)).float()


class AdaptationModule(nn.Module):
    """``forward(history_n) -> ẑ_p`` in the normalised units of z_p."""

    def __init__(self, obs_dim: int, priv_dim: int, hidden, activation, align: int = 0):
        super().__init__()
        self.net = mlp(obs_dim, hidden, priv_dim, activation, align)

    def forward(self, history_n: torch.Tensor) -> torch.Tensor:
        return self.net(history_n).float()


class ActorCritic(nn.Module):
    """Every trained module and both normalisers, built from the ``algo`` config.

    Args:
        cfg: the ``algo`` config node (:class:`ahc.rl.config.PpoCfg`).
        obs_dim: size of the flattened observation history, H·D.
        priv_dim: size of z_p (5: docs/design.md §7).
        action_dim: size of the action (12 joint targets).
    """

    def __init__(self, cfg, obs_dim: int, priv_dim: int, action_dim: int):
        super().__init__()
        net, norm = cfg.networks, cfg.normalization
        self.obs_dim, self.priv_dim, self.action_dim = obs_dim, priv_dim, action_dim
        kw = dict(clip=norm.clip, eps=norm.eps, enabled=norm.enabled)
        self.obs_norm = RunningNormalizer(obs_dim, **kw)
        self.priv_norm = RunningNormalizer(priv_dim, **kw)
        align = int(net.align_inputs)
        self.adaptation = AdaptationModule(obs_dim, priv_dim, net.adaptation_hidden, net.activation, align)
        self.actor = Actor(
            obs_dim, priv_dim, action_dim, net.actor_hidden, net.activation, cfg.init_noise_std, align
        )
        self.critic = Critic(obs_dim, priv_dim, net.critic_hidden, net.activation, align)

    def trained_parameters(self) -> list[nn.Parameter]:
        """What Adam steps: the three networks (the normalisers hold buffers only)."""
        return [*self.adaptation.parameters(), *self.actor.parameters(), *self.critic.parameters()]

    def policy_mean(self, history: torch.Tensor) -> torch.Tensor:
        """Raw history → action mean (normalise → adapt → act), the deterministic policy."""
        h = self.obs_norm(history)
        return self.actor(h, self.adaptation(h))

    def estimate_priv(self, history: torch.Tensor) -> torch.Tensor:
        """ẑ_p in physical units (de-normalised), for logging and evaluation."""
        z = self.adaptation(self.obs_norm(history))
        if not self.priv_norm.enabled:
            return z
        return z * (self.priv_norm.std + self.priv_norm.eps) + self.priv_norm.mean

    def policy_inference(self) -> PolicyInference:
        return PolicyInference(self)


class PolicyParts(Protocol):
    """What :class:`PolicyInference` reads: an :class:`ActorCritic` or a policy file's modules."""

    obs_norm: RunningNormalizer
    adaptation: AdaptationModule
    actor: Actor


class PolicyInference(nn.Module):
    """Export path: ``forward(history) -> action mean``; shares parameters with the trained modules.

    Only normalisation → adaptation module → actor MLP, no TensorDict, no sampling: trace it
    with ``torch.jit.trace`` or export it with ``torch.onnx.export`` / ``torch.export``.
    """

    def __init__(self, ac: PolicyParts):
        super().__init__()
        self.obs_norm, self.adaptation, self.actor = ac.obs_norm, ac.adaptation, ac.actor

    def forward(self, history: torch.Tensor) -> torch.Tensor:
        h = self.obs_norm(history)
        return self.actor(h, self.adaptation(h))
