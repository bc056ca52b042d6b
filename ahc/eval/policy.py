"""A run's policy as evaluation uses it: the checkpoint's actor-critic, deterministic, on a device.

``ahc eval`` (:mod:`ahc.eval.runner`), ``ahc play`` and ``ahc export`` load it here; the envs it
is rolled out in are :mod:`ahc.eval.evaluator`'s.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from omegaconf import DictConfig

from ahc.errors import ConfigError, RunDirError, brief
from ahc.rundir import RunDir, load_checkpoint

# Observation history (N, H·D) → action (N, 12), as Evaluator.rollout calls it.
Policy = Callable[[torch.Tensor], torch.Tensor]


def eval_device(cfg: DictConfig) -> torch.device:
    """The run's device (or ``device=``), as training resolves it; a one-line error without CUDA."""
    from ahc.placement import resolve_device

    try:
        device = resolve_device(cfg.device, cfg.sim)
    except RuntimeError as exc:
        raise ConfigError(f"device={cfg.device}: {str(exc).splitlines()[0]}") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device={cfg.device}: CUDA is not available on this machine")
    return device


def load_policy(cfg: DictConfig, ckpt: dict, device: torch.device) -> torch.nn.Module:
    """The checkpoint's actor-critic (built from the run's ``algo`` config), in eval mode."""
    from ahc import fingerprint
    from ahc.envs.observations import OBS_DIM, PRIVILEGED_KEYS
    from ahc.rl.networks import ActorCritic

    # Another run's networks: one line naming the key or the tensor, not torch's list of them.
    fingerprint.check(ckpt, cfg, path="checkpoint", resume=False)
    ac = ActorCritic(cfg.algo, int(cfg.env.history) * OBS_DIM, len(PRIVILEGED_KEYS), 12)
    try:
        ac.load_state_dict(ckpt["ppo"]["model"])
    except (KeyError, TypeError, RuntimeError) as exc:
        raise RunDirError(f"checkpoint does not match the run's config: {brief(exc)}") from None
    return ac.to(device).eval()


def run_policy(run: RunDir, cfg: DictConfig) -> tuple[Policy, torch.device, int]:
    """The deterministic policy of checkpoint ``eval.checkpoint`` on the run's device (``device=``),
    and the checkpoint's iteration. Sets torch's thread count (``torch_threads``) on the way."""
    ckpt = load_checkpoint(run, str(cfg.eval.checkpoint), map_location="cpu")
    device = eval_device(cfg)
    torch.set_num_threads(int(cfg.torch_threads))
    ac = load_policy(cfg, ckpt, device)
    return ac.policy_inference().eval(), device, int(ckpt["iteration"])
