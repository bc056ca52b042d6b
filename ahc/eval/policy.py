"""A run's policy as evaluation uses it: the checkpoint's actor-critic, deterministic, on a device.

``ahc eval`` (:mod:`ahc.eval.runner`), ``ahc play`` and ``ahc export`` load it here; the envs it
is rolled out in are :mod:`ahc.eval.evaluator`'s. ``eval.checkpoint=latest`` is
``checkpoints/latest.pt``, or the policy file ``RUN/policy.pt`` (:mod:`ahc.rl.policy_file`) in
a run folder without checkpoints (a run kept in ``results/``); ``eval.checkpoint=policy`` is
the policy file whatever else the folder holds.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from omegaconf import DictConfig

from ahc import fingerprint
from ahc.envs.observations import OBS_DIM, PRIVILEGED_KEYS
from ahc.errors import ConfigError, RunDirError, brief
from ahc.placement import resolve_device
from ahc.rl import policy_file
from ahc.rl.networks import ActorCritic
from ahc.rundir import RunDir, find_checkpoint

# Observation history (N, H·D) → action (N, 12), as Evaluator.rollout calls it.
Policy = Callable[[torch.Tensor], torch.Tensor]


def eval_device(cfg: DictConfig) -> torch.device:
    """The run's device (or ``device=``), as training resolves it; a one-line error without CUDA."""
    try:
        device = resolve_device(cfg.device, cfg.sim)
    except RuntimeError as exc:
        raise ConfigError(f"device={cfg.device}: {str(exc).splitlines()[0]}") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device={cfg.device}: CUDA is not available on this machine")
    return device


def load_policy(cfg: DictConfig, ckpt: dict, device: torch.device) -> ActorCritic:
    """The checkpoint's actor-critic (built from the run's ``algo`` config), in eval mode."""
    # Another run's networks: one line naming the key or the tensor, not torch's list of them.
    fingerprint.check(ckpt, cfg, path="checkpoint", resume=False)
    ac = ActorCritic(cfg.algo, int(cfg.env.history) * OBS_DIM, len(PRIVILEGED_KEYS), 12)
    try:
        ac.load_state_dict(ckpt["ppo"]["model"])
    except (KeyError, TypeError, RuntimeError) as exc:
        raise RunDirError(f"checkpoint does not match the run's config: {brief(exc)}") from None
    return ac.to(device).eval()


# eval.checkpoint's name for the policy file RUN/policy.pt.
POLICY = "policy"


def uses_policy_file(run: RunDir, name: str) -> bool:
    """Whether ``eval.checkpoint=name`` reads RUN/policy.pt rather than a checkpoint: ``policy``,
    or ``latest`` in a folder with no checkpoint at all (a run kept in results/)."""
    if name == POLICY:
        return True
    no_checkpoint = not run.checkpoint_path("latest").is_file() and not run.periodic_checkpoints()
    return name == "latest" and no_checkpoint and run.policy.is_file()


def policy_modules(
    run: RunDir, cfg: DictConfig, device: torch.device
) -> tuple[ActorCritic | policy_file.SlimPolicy, int, str]:
    """The modules of ``eval.checkpoint`` (an :class:`~ahc.rl.networks.ActorCritic`, or the
    policy file's :class:`~ahc.rl.policy_file.SlimPolicy`) in eval mode on ``device``, the
    iteration they were saved at, and the file they came from (relative to the run). ``latest``
    is the newest complete checkpoint (:func:`ahc.rundir.find_checkpoint`)."""
    name = str(cfg.eval.checkpoint)
    run.require()
    if uses_policy_file(run, name):
        if not run.policy.is_file():
            raise RunDirError(f"{run.root}: no policy file {run.policy.name}")
        state = policy_file.load(run.policy)
        want = int(cfg.env.history) * OBS_DIM
        if int(state["obs_dim"]) != want:
            raise RunDirError(
                f"{run.policy}: a policy of {state['obs_dim']} inputs; the run's config observes {want}"
            )
        return policy_file.modules(state).to(device), int(state["iteration"]), run.policy.name
    if name == "latest" and not run.checkpoints.is_dir() and not run.policy.is_file():
        raise RunDirError(f"{run.root}: no checkpoint latest.pt in checkpoints/ and no {run.policy.name}")
    path, ckpt = find_checkpoint(run, name, map_location="cpu")
    source = path.relative_to(run.root).as_posix() if path.is_relative_to(run.root) else str(path)
    return load_policy(cfg, ckpt, device), int(ckpt["iteration"]), source


def run_policy(run: RunDir, cfg: DictConfig, *, with_source: bool = False):
    """The deterministic policy of checkpoint ``eval.checkpoint`` on the run's device (``device=``),
    and the checkpoint's iteration (and with ``with_source`` the file it came from). Sets torch's
    thread count (``torch_threads``) on the way."""
    device = eval_device(cfg)
    torch.set_num_threads(int(cfg.torch_threads))
    modules, iteration, source = policy_modules(run, cfg, device)
    policy = modules.policy_inference().eval()
    return (policy, device, iteration, source) if with_source else (policy, device, iteration)
