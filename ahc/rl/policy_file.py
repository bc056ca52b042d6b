"""``RUN/policy.pt``: a run's policy alone, in a small file that outlives its checkpoints. Its
format, version 1, and how a script reads it without ahc: docs/design.md §4, "The policy file"."""

from __future__ import annotations

import pathlib

import torch
from torch import nn

from ahc.errors import RunDirError, brief
from ahc.rl.networks import Actor, AdaptationModule, PolicyInference
from ahc.rl.normalizer import RunningNormalizer
from ahc.rundir import atomic_save

FORMAT, VERSION = "ahc-policy", 1
KEYS = (
    "format", "version", "iteration", "env_steps", "history", "obs_step_dim", "obs_dim", "priv_dim",
    "action_dim", "activation", "actor_hidden", "adaptation_hidden", "align_inputs", "obs_norm",
    "priv_norm", "adaptation", "actor", "log_std",
)  # fmt: skip


def _tensors(module: nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().float().cpu().clone() for k, v in module.state_dict().items()}


def _norm(norm: RunningNormalizer) -> dict:
    return {
        "enabled": bool(norm.enabled),
        "clip": float(norm.clip),
        "eps": float(norm.eps),
        "mean": norm.mean.detach().float().cpu().clone(),
        "std": norm.std.detach().float().cpu().clone(),
    }


def policy_state(ac, cfg, *, iteration: int, env_steps: int) -> dict:
    """The file's contents from an :class:`~ahc.rl.networks.ActorCritic` and the run's config
    (``cfg.env.history``, ``cfg.algo.networks``)."""
    net = cfg.algo.networks
    history = int(cfg.env.history)
    return {
        "format": FORMAT,
        "version": VERSION,
        "iteration": int(iteration),
        "env_steps": int(env_steps),
        "history": history,
        "obs_step_dim": int(ac.obs_dim) // history,
        "obs_dim": int(ac.obs_dim),
        "priv_dim": int(ac.priv_dim),
        "action_dim": int(ac.action_dim),
        "activation": str(net.activation),
        "actor_hidden": [int(w) for w in net.actor_hidden],
        "adaptation_hidden": [int(w) for w in net.adaptation_hidden],
        "align_inputs": int(net.align_inputs),
        "obs_norm": _norm(ac.obs_norm),
        "priv_norm": _norm(ac.priv_norm),
        "adaptation": _tensors(ac.adaptation.net),
        "actor": _tensors(ac.actor.net),
        "log_std": ac.actor.log_std.detach().float().cpu().clone(),
    }


def save(path: pathlib.Path, ac, cfg, *, iteration: int, env_steps: int) -> None:
    """Write the policy file atomically (a reader never sees a torn file)."""
    atomic_save(policy_state(ac, cfg, iteration=iteration, env_steps=env_steps), path)


def load(path: pathlib.Path) -> dict:
    """The file's contents, or a one-line :class:`RunDirError`."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a torn or foreign file
        raise RunDirError(f"{path}: corrupt policy file ({brief(exc)})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise RunDirError(f"{path}: not an ahc policy file")
    if state.get("version") != VERSION:
        raise RunDirError(f"{path}: policy file version {state.get('version')!r}; this ahc reads {VERSION}")
    missing = [k for k in KEYS if k not in state]
    if missing:
        raise RunDirError(f"{path}: policy file without {', '.join(missing)}")
    return state


class SlimPolicy(nn.Module):
    """The policy file's modules as training built them (``obs_norm``, ``adaptation``, ``actor``,
    ``priv_norm``), so that :class:`~ahc.rl.networks.PolicyInference` and ``ahc export`` run
    them as they run a checkpoint's :class:`~ahc.rl.networks.ActorCritic`."""

    def __init__(self, state: dict):
        super().__init__()
        s = state
        self.obs_dim, self.priv_dim, self.action_dim = (
            int(s["obs_dim"]),
            int(s["priv_dim"]),
            int(s["action_dim"]),
        )
        self.obs_norm = _normalizer(s["obs_norm"], self.obs_dim)
        self.priv_norm = _normalizer(s["priv_norm"], self.priv_dim)
        align, act = int(s["align_inputs"]), str(s["activation"])
        self.adaptation = AdaptationModule(self.obs_dim, self.priv_dim, s["adaptation_hidden"], act, align)
        self.actor = Actor(self.obs_dim, self.priv_dim, self.action_dim, s["actor_hidden"], act, 1.0, align)
        with torch.no_grad():
            self.adaptation.net.load_state_dict(s["adaptation"])
            self.actor.net.load_state_dict(s["actor"])
            self.actor.log_std.copy_(s["log_std"])

    def policy_inference(self) -> PolicyInference:
        return PolicyInference(self)


def _normalizer(d: dict, dim: int) -> RunningNormalizer:
    norm = RunningNormalizer(dim, clip=float(d["clip"]), eps=float(d["eps"]), enabled=bool(d["enabled"]))
    # forward reads only the float32 mean and std: the file keeps those.
    norm.mean.copy_(d["mean"])
    norm.std.copy_(d["std"])
    return norm


def modules(state: dict) -> SlimPolicy:
    """The file's policy in eval mode, on the CPU; a one-line error for a file whose tensors do
    not fit its own description."""
    try:
        return SlimPolicy(state).eval()
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise RunDirError(f"policy file does not match its own layout: {brief(exc)}") from None
