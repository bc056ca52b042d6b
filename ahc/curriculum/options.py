"""Torch-free pieces shared by the config validators and the curricula.

Kept apart so that validating a config (``ahc show``) does not import torch.
"""

from __future__ import annotations

import typing

# The curriculum options: the config groups' types and the names the code checks against.
VelocityCurriculumName = typing.Literal["elo", "grid", "uniform"]
VELOCITY_CURRICULA = typing.get_args(VelocityCurriculumName)
PayloadCurriculumName = typing.Literal["staged", "fixed", "none"]
PAYLOAD_CURRICULA = typing.get_args(PayloadCurriculumName)
# The win-rate statistic of the staged payload curriculum's saturation test (Eq 10).
StageStatistic = typing.Literal["smoothed", "won", "eq10"]
STAGE_STATISTICS = typing.get_args(StageStatistic)
# The matchup success tests (ahc.curriculum.gate).
SuccessRule = typing.Literal["ahc", "wtw"]
# What the energy test compares with γ_en (ahc.curriculum.gate.energy_statistic), and how γ_en
# is set per |v_x| band: `fixed` values, or `follow`, a running quantile of the policy's own.
EnergyStatistic = typing.Literal["segment", "step_mean"]
ThresholdRule = typing.Literal["follow", "fixed"]
ENERGY_STATISTICS = typing.get_args(EnergyStatistic)
THRESHOLD_RULES = typing.get_args(ThresholdRule)
# The Elo curriculum's readings of Eq 3, its update's players and a new task's rating (ahc.curriculum.elo).
PolicyScore = typing.Literal["mean_win", "paper"]
Participants = typing.Literal["played", "active"]
NewTaskRating = typing.Literal["parent", "policy", "initial"]
POLICY_SCORES = typing.get_args(PolicyScore)
PARTICIPANTS = typing.get_args(Participants)
NEW_TASK_RATINGS = typing.get_args(NewTaskRating)
# How the grid curriculum's weights grow (ahc.curriculum.grid).
GridRule = typing.Literal["wtw", "once"]
GRID_RULES = typing.get_args(GridRule)

# A grid extent must be a whole number of cells; this tolerance only absorbs the float error
# of configs like [-1.05, 1.05] / 0.1, never a real remainder.
WHOLE_CELLS_RTOL = 1e-6


def cells_along(lo: float, hi: float, resolution: float) -> int:
    """Number of cells of ``resolution`` in ``[lo, hi]``; ValueError if it is not whole."""
    count = (hi - lo) / resolution
    n = round(count)
    if n < 1 or abs(count - n) > WHOLE_CELLS_RTOL * max(1.0, count):
        raise ValueError(f"[{lo:g}, {hi:g}] is not a whole number of {resolution:g} cells")
    return n


def centres_in(lo: float, hi: float, resolution: float, box: tuple[float, float]) -> list[float]:
    """Centres of the cells along one axis that lie inside ``box`` (the initial-cell rule)."""
    tol = WHOLE_CELLS_RTOL * resolution
    centres = (lo + (i + 0.5) * resolution for i in range(cells_along(lo, hi, resolution)))
    return [c for c in centres if box[0] - tol <= c <= box[1] + tol]
