"""What a checkpoint must match to be loaded: the config values that decide its tensors.

A checkpoint carries them (its ``fingerprint``). Resuming a run compares all of them with the
config it resumes with, evaluating one (``ahc eval``, ``play``, ``export``) those of the
networks, so that a checkpoint of other networks, another env count or another command grid is
one error line naming the key, before anything is rewritten, instead of torch's traceback from
``load_state_dict``. A checkpoint older than the fingerprint is compared through the config it
holds, where it holds one, and in any case by its tensors' shapes (:func:`check`).
"""

from __future__ import annotations

import pathlib
from collections.abc import Mapping, Sequence

import torch
from omegaconf import DictConfig, OmegaConf

from ahc.envs.observations import OBS_DIM, PRIVILEGED_KEYS
from ahc.errors import RunDirError
from ahc.rl.networks import ActorCritic
from ahc.rundir import is_portable

# What shapes (and computes) the networks: all that evaluation loads.
POLICY_KEYS = (
    "env.history",
    "algo.networks.actor_hidden",
    "algo.networks.critic_hidden",
    "algo.networks.adaptation_hidden",
    "algo.networks.activation",
)
# What shapes the rest of a training checkpoint: the per-env buffers, the curricula's grid and
# state, the gate's segment log.
RUN_KEYS = (
    "env.num_envs",
    "commands.vx_limits",
    "commands.wz_limits",
    "commands.resolution",
    "curriculum.name",
    "payload.name",
    "gate.log_segments",
)
# The code's own sizes (the observation layout, z_p, the action): a checkpoint of an older
# layout does not fit the networks of this one.
NUM_ACTIONS = 12
# The number of ranks is recorded, not compared: a run resumed on another number keeps its
# networks, optimiser and curricula and resets its envs (ahc.training.Trainer.load_state_dict).
RANKS = "ranks"
# A training checkpoint's top-level entries (and the learner's) that resuming reads.
RUN_ENTRIES = ("env_steps", "ppo", "velocity", "payload", "gate", "task", "sim", "priv", "torch_rng")
# Those of a portable checkpoint (ahc.portable): the same less the envs' state.
PORTABLE_ENTRIES = ("env_steps", "ppo", "velocity", "payload", "gate", "task", "torch_rng")
PPO_ENTRIES = ("model", "optimizer")


def code_sizes() -> dict[str, int]:
    return {"obs_dim": OBS_DIM, "priv_dim": len(PRIVILEGED_KEYS), "actions": NUM_ACTIONS}


def fingerprint(cfg: DictConfig | Mapping, ranks: int) -> dict:
    """The values of ``cfg`` (a config or its container) a checkpoint of it must match."""
    out = {key: _select(cfg, key) for key in (*POLICY_KEYS, *RUN_KEYS)}
    return {**out, **code_sizes(), RANKS: int(ranks)}


def _select(cfg, key: str):
    node = cfg
    for part in key.split("."):
        if isinstance(node, DictConfig | Mapping) and part in node:
            node = node[part]
        else:
            return None
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node


def saved_fingerprint(ckpt: Mapping) -> dict | None:
    """The checkpoint's fingerprint, or one derived from the config it holds (older checkpoints),
    or None (a slim checkpoint: iteration and networks only). The code's sizes are not derived:
    an older checkpoint was written by code of unknown sizes, and its shapes say them."""
    saved = ckpt.get("fingerprint")
    if isinstance(saved, Mapping):
        return dict(saved)
    config = ckpt.get("config")
    if isinstance(config, Mapping):
        return {key: _select(config, key) for key in (*POLICY_KEYS, *RUN_KEYS)}
    return None


def check(ckpt: Mapping, cfg: DictConfig, *, path: pathlib.Path | str, ranks: int = 1, resume: bool) -> None:
    """Raise a one-line :class:`RunDirError` if checkpoint ``ckpt`` (read from ``path``) cannot be
    loaded under ``cfg``: for resuming (``resume``, on ``ranks`` ranks) every key of the
    fingerprint and every entry resuming reads, otherwise (evaluation) the networks'."""
    keys = [*POLICY_KEYS, *(RUN_KEYS if resume else ()), *code_sizes()]
    saved = saved_fingerprint(ckpt)
    if saved is not None:
        now = fingerprint(cfg, ranks)
        # A key the checkpoint's config did not have yet (None) says nothing.
        diff = [k for k in keys if saved.get(k) is not None and saved[k] != now[k]]
        if diff:
            k = diff[0]
            more = f" (and {len(diff) - 1} more: {', '.join(diff[1:])})" if len(diff) > 1 else ""
            fix = "resume with the run's own values" if resume else "evaluate it with the run's own config"
            raise RunDirError(
                f"{path}: made with {k}={_show(saved[k])}, the config has {k}={_show(now[k])}{more}; {fix}"
            )
    if resume:
        check_entries(ckpt, path)
    _check_networks(ckpt, cfg, path)
    if resume and not is_portable(ckpt):
        _check_buffers(ckpt, cfg, path, ranks)


def _show(v) -> str:
    return str(v).replace(" ", "") if isinstance(v, list | tuple) else str(v)


def check_entries(ckpt: Mapping, path) -> None:
    """A one-line :class:`RunDirError` unless ``ckpt`` holds every entry resuming reads (those of
    a portable checkpoint, where it is one)."""
    portable = is_portable(ckpt)
    missing = [k for k in (PORTABLE_ENTRIES if portable else RUN_ENTRIES) if k not in ckpt]
    ppo = ckpt.get("ppo")
    if isinstance(ppo, Mapping):
        missing += [f"ppo.{k}" for k in PPO_ENTRIES if k not in ppo]
    elif "ppo" in ckpt:
        missing.append("ppo (not a dict)")
    if missing:
        kind = "portable" if portable else "training"
        raise RunDirError(
            f"{path}: not a whole {kind} checkpoint (no {', '.join(missing)}): it cannot be resumed"
        )


def network_shapes(cfg: DictConfig) -> dict[str, tuple[int, ...]]:
    """The state-dict shapes of the actor-critic ``cfg`` builds (networks and normalisers)."""
    sizes = code_sizes()
    # On the CPU: milliseconds at the paper's sizes (the meta device would import torch's
    # compiler, seconds).
    ac = ActorCritic(cfg.algo, int(cfg.env.history) * sizes["obs_dim"], sizes["priv_dim"], sizes["actions"])
    return {k: tuple(v.shape) for k, v in ac.state_dict().items()}


def _check_networks(ckpt: Mapping, cfg: DictConfig, path) -> None:
    ppo = ckpt.get("ppo")
    model = ppo.get("model") if isinstance(ppo, Mapping) else None
    if not isinstance(model, Mapping):
        raise RunDirError(f"{path}: holds no networks (no ppo.model)")
    want = network_shapes(cfg)
    have = {k: tuple(v.shape) for k, v in model.items() if isinstance(v, torch.Tensor)}
    missing = [k for k in want if k not in have]
    extra = [k for k in model if k not in want]
    wrong = [k for k in want if k in have and have[k] != want[k]]
    hint = f"the config's networks (env.history={cfg.env.history}, algo.networks.*) are not the checkpoint's"
    if wrong:
        k = wrong[0]
        raise RunDirError(f"{path}: ppo.model.{k} has shape {list(have[k])}, not {list(want[k])}: {hint}")
    if missing or extra:
        what = f"lacks ppo.model.{missing[0]}" if missing else f"holds ppo.model.{extra[0]}, unknown here"
        raise RunDirError(f"{path}: {what}: {hint}")


def _check_buffers(ckpt: Mapping, cfg: DictConfig, path, ranks: int) -> None:
    """The per-env buffers of rank 0 against env.num_envs / ranks and env.history (when the ranks
    are the checkpoint's: on another number the envs start afresh)."""
    saved_ranks = ckpt.get("world_size", 1)
    if saved_ranks != ranks:
        return
    n = int(cfg.env.num_envs) // max(1, ranks)
    checks: Sequence[tuple[str, object, tuple[int | None, ...]]] = [
        ("priv", ckpt.get("priv"), (n, code_sizes()["priv_dim"])),
        ("task.history", _get(ckpt, "task", "history"), (n, int(cfg.env.history), code_sizes()["obs_dim"])),
    ]
    for name, t, want in checks:
        if t is None and name != "priv":
            continue  # a layout of its time: the trainer's load_state_dict judges it
        if not isinstance(t, torch.Tensor):
            raise RunDirError(f"{path}: {name} is not a tensor: not a whole training checkpoint")
        if tuple(t.shape) != want:
            raise RunDirError(
                f"{path}: {name} has shape {list(t.shape)}, env.num_envs={cfg.env.num_envs} over {ranks} "
                f"rank(s) and env.history={cfg.env.history} want {list(want)}; resume with the run's own values"
            )
    if ranks > 1:
        others = ckpt.get("ranks")
        if not isinstance(others, Sequence) or len(others) != ranks - 1:
            raise RunDirError(f"{path}: lacks the state of its {ranks - 1} other rank(s)")


def _get(tree: Mapping, *keys):
    for k in keys:
        if not isinstance(tree, Mapping) or k not in tree:
            return None
        tree = tree[k]
    return tree
