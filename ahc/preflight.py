"""Checks of the machine a command is about to use, made before it computes or writes anything.

A config can be valid and still not run here: its output folder is read-only, ``sim=warp`` asks
for CUDA on a CPU machine, the Menagerie model cannot be fetched offline, a logger's package is
missing. Each of these fails with one :class:`~ahc.errors.ConfigError` line at the start of
``ahc train`` / ``eval`` / ``export`` / ``report`` / ``ablate``, before a run folder exists or
an evaluation has run, instead of after minutes of work (or leaving a stub folder behind).
"""

from __future__ import annotations

import os
import pathlib
import tempfile

from omegaconf import DictConfig

from ahc.errors import ConfigError, brief


def writable(path: str | os.PathLike, label: str) -> None:
    """``path`` is a folder this process can write into, or one it can create.

    Probed by creating (and removing) an empty folder in ``path`` or in its nearest existing
    ancestor: permission bits do not tell of a read-only mount, or of root on /proc.
    """
    target = pathlib.Path(path).expanduser().absolute()
    probe = target
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError(f"{label}: {probe} is a file, not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".ahc-write-test-", dir=probe))
    except OSError as exc:
        where = "" if probe == target else f" (no folder can be made in {probe})"
        raise ConfigError(f"{label}: cannot write there: {exc.strerror}{where}") from None


def environment(cfg: DictConfig, *, logger: bool = True) -> None:
    """What the composed config needs from this machine: devices, simulator, robot model and (for
    training, ``logger``) the logger's package."""
    _devices(cfg)
    _robot(cfg)
    if logger and "logger" in cfg:
        from ahc.loggers import require_backend

        require_backend(cfg.logger)


def _devices(cfg: DictConfig) -> None:
    import torch

    device = str(cfg.get("device", "auto"))
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"device={device}: CUDA is not available on this machine (device=auto or cpu)")
    if cfg.sim.name != "warp":
        return
    try:
        import ahc.envs.sim.warp_gpu  # noqa: F401
    except ImportError as exc:
        raise ConfigError(f"sim=warp needs MuJoCo Warp ({brief(exc)}); sim=mujoco runs on the CPU") from None
    from ahc.placement import resolve_device

    resolve_device(cfg.device, cfg.sim)


def _robot(cfg: DictConfig) -> None:
    if cfg.robot.model.source == "menagerie":
        from ahc.envs.robots.builder import menagerie_model

        menagerie_model(cfg.robot)
