"""Validator of the training loop's config section (`train`, with `torch_threads` and `device`).

Beside :mod:`ahc.training`, which reads them, but apart from it: validating a config (``ahc
show``) must not import the trainer, the simulators and the learner.
"""

from __future__ import annotations

from omegaconf import DictConfig

from ahc.config import auto_or_boolean, get, positive_int, register_validator
from ahc.envs.config import MAX_THREADS
from ahc.errors import ConfigError


@register_validator
def validate_train(cfg: DictConfig) -> None:
    if "train" not in cfg:
        return
    for key in ("iterations", "checkpoint_every", "snapshot_every", "log_every", "reward_window"):
        positive_int(cfg, f"train.{key}")
    keep = get(cfg, "train.keep_checkpoints")
    if isinstance(keep, bool) or not isinstance(keep, int) or keep < 0:
        raise ConfigError(f"train.keep_checkpoints={keep!r}: must be a non-negative integer (0 keeps all)")
    auto_or_boolean(cfg, "train.cuda_graph")
    positive_int(cfg, "train.cuda_graph_warmup")
    threads = positive_int(cfg, "torch_threads")
    if threads > MAX_THREADS:
        raise ConfigError(f"torch_threads={threads}: more than any machine's cores (at most {MAX_THREADS})")
    device = str(get(cfg, "device"))
    if device not in ("auto", "cpu") and not device.startswith("cuda"):
        raise ConfigError(f"device={device!r}: must be auto, cpu or cuda[:N]")
