"""The curricula of AHC (paper §III): velocity (``elo``, ``grid``, ``uniform``), payload and gate.

Pure torch, no simulator. Start from :func:`build_curricula`::

    from ahc.curriculum import build_curricula
    velocity, payload, gate = build_curricula(cfg, num_envs=4096, device=placement.device)

Names are loaded on first use, so that validating a config (which imports
``ahc.curriculum.config``) does not import every curriculum.
"""

import importlib

_EXPORTS = {
    "VelocityCurriculum": "base",
    "EloCurriculum": "elo",
    "elo_update": "elo",
    "pfsp_probabilities": "elo",
    "Curricula": "factory",
    "build_curricula": "factory",
    "GateParams": "gate",
    "SuccessGate": "gate",
    "CommandGrid": "command_grid",
    "GridSpec": "command_grid",
    "PayloadCurriculum": "payload",
    "StagedPayload": "payload",
    "FixedPayload": "payload",
    "NoPayload": "payload",
    "UniformCurriculum": "uniform",
    "GridCurriculum": "grid",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'ahc.curriculum' has no attribute {name!r}")
    return getattr(importlib.import_module(f"ahc.curriculum.{_EXPORTS[name]}"), name)
