"""Control curriculum: every cell of the grid active from the start, sampled uniformly."""

from __future__ import annotations

import torch
from torch import Tensor

from ahc.curriculum.base import VelocityCurriculum
from ahc.curriculum.command_grid import CommandGrid


class UniformCurriculum(VelocityCurriculum):
    """All cells active, P(cell) = 1 / n_cells; matchups are still recorded for the summary."""

    name = "uniform"

    def __init__(self, grid: CommandGrid, *, seed: int, device: torch.device | str):
        super().__init__(grid, seed=seed, device=device)
        self.active.fill_(True)

    def _probabilities(self) -> Tensor:
        return torch.full(
            (self.grid.n_cells,), 1.0 / self.grid.n_cells, dtype=torch.float64, device=self.device
        )

    def _apply_batch(self, wins: Tensor, games: Tensor) -> dict[str, Tensor]:
        return {}
