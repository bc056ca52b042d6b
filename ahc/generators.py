"""The seeded ``torch.Generator`` each stateful part owns (curricula, task, PPO), and its
checkpoint state."""

from __future__ import annotations

from typing import Any

import torch


def make_generator(seed: int, device: torch.device | str) -> torch.Generator:
    """A generator on ``device`` seeded with ``seed``."""
    g = torch.Generator(device=device)
    g.manual_seed(int(seed))
    return g


def generator_state(g: torch.Generator) -> dict[str, Any]:
    return {"device": g.device.type, "state": g.get_state()}


def load_generator_state(g: torch.Generator, state: dict[str, Any], fallback_seed: int) -> bool:
    """Restore ``g`` and return True; a state saved on another device type (CPU and CUDA layouts
    differ) cannot be restored, so ``g`` is re-seeded from ``fallback_seed`` and False returned:
    the run resumes with the right state, only its later draws differ from an uninterrupted run."""
    if state["device"] == g.device.type:
        # A checkpoint loaded with map_location=cuda holds the state on the GPU; set_state
        # takes a CPU byte tensor.
        g.set_state(state["state"].cpu())
        return True
    g.manual_seed(int(fallback_seed))
    return False
