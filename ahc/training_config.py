"""The ``train`` config group, the training loop's settings, as a dataclass (Hydra's structured
configs, in its ConfigStore), and the checks of the top-level keys the loop reads beside it
(``torch_threads``, ``device``).

Beside :mod:`ahc.training`, which reads them, but apart from it: validating a config (``ahc
show``) must not import the trainer, the simulators and the learner.
"""

from __future__ import annotations

from dataclasses import dataclass

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from ahc.config import BadValue, auto_or_boolean, get, positive, positive_int, register_validator
from ahc.envs.config import MAX_THREADS
from ahc.errors import ConfigError


@dataclass
class TrainCfg:
    """The training loop; what it writes: docs/design.md §4."""

    iterations: int = 1500
    # Checkpoints (atomic) every K iterations and at the end; `latest.pt` always the newest.
    checkpoint_every: int = 100
    # Periodic checkpoints kept (oldest deleted first); 0 keeps all. A paper-size checkpoint is
    # ~30 MB (networks + Adam state), so a 30k-iteration run would otherwise fill gigabytes.
    keep_checkpoints: int = 5
    snapshot_every: int = 10  # curriculum snapshots for Fig 3 / Fig 7: cheap (a few kB), so often
    log_every: int = 10  # log line / progress refresh period (iterations) when not on a terminal
    # Finished episodes in the rolling mean reward (the progress bar, Train/mean_reward): rsl_rl's
    # 100. A whole iteration's episodes count even past it (thousands of envs end more at once).
    reward_window: int = 100
    # Replay each collection step (the policy's act + the task's step, physics included) as one
    # captured CUDA graph: eager PyTorch launches the task's hundreds of small kernels one by one
    # while the GPU waits (docs/benchmarks.md, "Raw physics and collection"). auto: on when the simulator can
    # be recorded (sim=warp on CUDA); false: eager (for debugging); true: required.
    cuda_graph: bool | str = "auto"
    cuda_graph_warmup: int = 3  # eager steps before the capture (lazy initialisation happens there)
    # Stop with a checkpoint at the first iteration boundary this many seconds after the trainer
    # started building (the simulator's compile included), as a stop signal would, and exit 0;
    # null: none. For a slot of fixed length, where a signal at its end is the only other stop.
    # A setting of this command only: a resume does not take it from the run's saved overrides.
    time_limit_s: float | None = None

    def __post_init__(self) -> None:
        for key in ("iterations", "checkpoint_every", "snapshot_every", "log_every", "reward_window"):
            positive_int(self, key)
        if self.keep_checkpoints < 0:
            keep = self.keep_checkpoints
            raise BadValue(f"keep_checkpoints={keep!r}: must be a non-negative integer (0 keeps all)")
        auto_or_boolean(self, "cuda_graph")
        positive_int(self, "cuda_graph_warmup")
        if self.time_limit_s is not None:
            positive(self, "time_limit_s")


ConfigStore.instance().store(group="train", name="default", node=TrainCfg)


@register_validator
def validate_threads_and_device(cfg: DictConfig) -> None:
    """conf/config.yaml's torch_threads and device (top-level keys, no group's), where the training
    loop's config is."""
    if "train" not in cfg:
        return
    threads = positive_int(cfg, "torch_threads")
    if threads > MAX_THREADS:
        raise ConfigError(f"torch_threads={threads}: more than any machine's cores (at most {MAX_THREADS})")
    device = str(get(cfg, "device"))
    if device not in ("auto", "cpu") and not device.startswith("cuda"):
        raise ConfigError(f"device={device!r}: must be auto, cpu or cuda[:N]")
