"""The Walk-These-Ways grid adaptive curriculum (paper Eq 1; Margolis et al.), the baseline."""

from __future__ import annotations

import torch
from torch import Tensor

from ahc.curriculum.base import VelocityCurriculum
from ahc.curriculum.command_grid import CommandGrid
from ahc.curriculum.options import GRID_RULES


class GridCurriculum(VelocityCurriculum):
    """Cell weights w ∈ [0, 1]; a cell is sampled with probability w / Σ w (Eq 1).

    ``rule="wtw"`` is Walk-These-Ways' ``RewardThresholdCurriculum.update`` (go1_gym), which runs
    at every command resample with that step's finished segments: each cell with a success in
    the call gets ``+increment`` once (a fancy-indexed assignment), then *every* successful
    matchup adds ``+increment`` to its cell and each of its 8 neighbours (WTW's ``local_range``
    of 0.55 on a 0.5 grid), each addition capped at 1. Additions only grow and the cap is the
    same, so a whole iteration's record() calls are applied at once in :meth:`update`:
    ``w ← min(w + increment · (calls with a success in the cell + successful matchups whose
    3×3 block holds the cell), 1)``. One difference remains: WTW's weights change between
    resamples of an iteration, these once per iteration (24 control steps).

    ``rule="once"`` is a simpler reading: a cell with a success and its neighbours get
    ``+increment`` once per update however many matchups succeeded (``increment=1`` is Eq 1 as
    the paper prints it). Weights never decay; the initially active cells start at weight 1, the
    rest at 0.
    """

    name = "grid"

    def __init__(
        self,
        grid: CommandGrid,
        *,
        increment: float,
        rule: str = "wtw",
        seed: int,
        device: torch.device | str,
    ):
        super().__init__(grid, seed=seed, device=device)
        if not 0.0 < increment <= 1.0:
            raise ValueError(f"increment={increment!r}: must be in (0, 1]")
        if rule not in GRID_RULES:
            raise ValueError(f"rule={rule!r}: must be one of {', '.join(GRID_RULES)}")
        self.increment = float(increment)
        self.rule = rule
        self.weights = self._persist("weights", self.active.double(), fingerprint=True)
        # Per cell: record() calls of this iteration in which the cell had a success (checkpoints
        # from before rule="wtw" lack them). Over K ranks a step's success in a cell counts once
        # per rank that had one.
        self._success_calls = self._persist(
            "success_calls",
            torch.zeros(grid.n_cells, dtype=torch.float64, device=self.device),
            ranks="sum",
            optional=True,
        )
        self._hit = torch.zeros_like(self._success_calls)

    def record(self, cell_idx: Tensor, success: Tensor, mask: Tensor | None = None) -> None:
        super().record(cell_idx, success, mask)
        if self.rule != "wtw":
            return
        won = success.to(device=self.device, dtype=torch.float64)
        if mask is not None:
            won = won * mask.to(device=self.device, dtype=torch.float64)
        self._hit.zero_().index_add_(0, cell_idx.to(self.device), won)
        self._success_calls += (self._hit > 0).double()

    def _probabilities(self) -> Tensor:
        return self.weights / self.weights.sum()

    def _apply_batch(self, wins: Tensor, games: Tensor) -> dict[str, Tensor]:
        g = self.grid
        wins = torch.where(self.active, wins, 0.0)
        before = self.active.clone()
        if self.rule == "wtw":
            # Successful matchups whose 3×3 block holds each cell.
            spread = (wins[:, None] * g.block_mask).reshape(-1)
            block_wins = torch.zeros_like(wins).index_add_(0, g.block.reshape(-1), spread)
            calls = torch.where(self.active, self._success_calls, 0.0)
            bumps = calls + block_wins
            self._success_calls.zero_()
        else:
            bumps = g.expand(wins > 0).double()
        touched = bumps > 0
        self.weights.copy_((self.weights + self.increment * bumps).clamp(max=1.0))
        torch.gt(self.weights, 0, out=self.active)
        return {"touched_cells": touched.sum(), "new_tasks": (self.active & ~before).sum()}

    def _snapshot_extra(self) -> dict[str, Tensor]:
        return {"weights": self.weights.clone()}
