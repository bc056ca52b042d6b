"""The Walk-These-Ways grid adaptive curriculum (paper Eq 1; Margolis et al.), the baseline."""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

from ahc.curriculum.base import VelocityCurriculum
from ahc.curriculum.grid import CommandGrid


class GridCurriculum(VelocityCurriculum):
    """Cell weights w ∈ [0, 1]; a cell is sampled with probability w / Σ w (Eq 1).

    Per :meth:`update`, every cell that had a successful matchup in the batch, and each of its
    8 neighbours, gets ``w ← min(w + increment, 1)`` once (however many successes touched it),
    as WTW's code does per update. ``increment = 1`` is Eq 1 exactly (set to 1); WTW's code uses
    0.2. Weights never decay; the initially active cells start at weight 1, the rest at 0.
    """

    name = "grid"

    def __init__(self, grid: CommandGrid, *, increment: float, seed: int, device: torch.device | str):
        super().__init__(grid, seed=seed, device=device)
        if not 0.0 < increment <= 1.0:
            raise ValueError(f"increment={increment!r}: must be in (0, 1]")
        self.increment = float(increment)
        self.weights = self.active.double()

    def _probabilities(self) -> Tensor:
        return self.weights / self.weights.sum()

    def _apply_batch(self, wins: Tensor, games: Tensor) -> dict[str, Tensor]:
        touched = self.grid.expand(self.active & (wins > 0))
        before = self.active.clone()
        self.weights.copy_(torch.where(touched, (self.weights + self.increment).clamp(max=1.0), self.weights))
        torch.gt(self.weights, 0, out=self.active)
        return {"touched_cells": touched.sum(), "new_tasks": (self.active & ~before).sum()}

    def _snapshot_extra(self) -> dict[str, Tensor]:
        return {"weights": self.weights.clone()}

    def _extra_state(self) -> dict[str, Any]:
        return {"weights": self.weights.clone()}

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        self.weights.copy_(state["weights"])
