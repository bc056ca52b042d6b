"""Payload curricula (paper §III-B, Table I, Eq 10): ``staged``, ``fixed`` and ``none``.

API: ``sample(n) -> (n,) float32`` masses in kg (one per reset env), ``step(summary) -> bool``
once per iteration with the velocity curriculum's :meth:`summary`, the 1-based ``stage``
property, ``state_dict()`` / ``load_state_dict()``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torch import Tensor

from ahc.curriculum.base import sample_categorical
from ahc.generators import generator_state, load_generator_state, make_generator


def _as_float(x: Tensor | float) -> float:
    return float(x.item()) if isinstance(x, Tensor) else float(x)


class PayloadCurriculum:
    """A mixture of payload ranges per stage, mass uniform inside the drawn range."""

    name = "base"

    def __init__(
        self, stages: Sequence[tuple[Sequence[Sequence[float]], Sequence[float]]], *, seed: int, device
    ):
        self.device = torch.device(device)
        self.seed = int(seed)
        self.generator = make_generator(seed, self.device)
        f64 = dict(dtype=torch.float64, device=self.device)
        self._ranges = [torch.tensor([list(map(float, r)) for r in ranges], **f64) for ranges, _ in stages]
        self._weights = [torch.tensor(list(map(float, w)), **f64) for _, w in stages]
        # The current stage's ranges and weights, padded to the widest stage with zero weight, in
        # persistent buffers changed in place: a captured CUDA graph samples from their addresses.
        k = max(len(w) for w in self._weights)
        self._cur_ranges = torch.zeros((k, 2), **f64)
        self._cur_weights = torch.zeros(k, **f64)
        self._set_stage(0)  # 0-based internally

    def _set_stage(self, stage: int) -> None:
        self._stage = stage
        ranges, weights = self._ranges[stage], self._weights[stage]
        self._cur_ranges.zero_()[: len(weights)] = ranges
        self._cur_weights.zero_()[: len(weights)] = weights

    @property
    def stage(self) -> int:
        """The current stage, 1-based as in Table I."""
        return self._stage + 1

    @property
    def num_stages(self) -> int:
        return len(self._ranges)

    def ranges(self, stage: int | None = None) -> tuple[Tensor, Tensor]:
        """(ranges (k, 2), weights (k,)) of a 1-based stage (default: the current one)."""
        i = self._stage if stage is None else stage - 1
        return self._ranges[i], self._weights[i]

    def sample(self, n: int) -> Tensor:
        """(n,) float32 payload masses (kg): a range with its stage weight, then uniform in it."""
        if n == 0:
            return torch.empty(0, dtype=torch.float32, device=self.device)
        pick = sample_categorical(self._cur_weights, n, self.generator)
        u = torch.rand(n, generator=self.generator, dtype=torch.float64, device=self.device)
        lo, hi = self._cur_ranges[pick, 0], self._cur_ranges[pick, 1]
        return (lo + u * (hi - lo)).float()

    def step(self, summary: Mapping[str, Tensor]) -> bool:
        """Once per iteration; True when the stage advanced. Only ``staged`` ever advances."""
        return False

    def state_dict(self) -> dict[str, Any]:
        return {"name": self.name, "stage": self._stage, "generator": generator_state(self.generator)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state.get("name") != self.name:
            raise ValueError(
                f"payload state is for {state.get('name')!r}, this payload curriculum is {self.name!r}"
            )
        stage = int(state["stage"])
        if not 0 <= stage < self.num_stages:
            raise ValueError(f"payload state is at stage {stage + 1}, config has {self.num_stages}")
        self._set_stage(stage)
        load_generator_state(self.generator, state["generator"], self.seed + stage)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(stage {self.stage}/{self.num_stages}, device={self.device})"


class StagedPayload(PayloadCurriculum):
    """Table I stages; advance when the velocity curriculum saturates (Eq 10).

    Exactly: after each iteration's :meth:`step` the last ΔT + 1 values of the summary's
    ``max_vx`` (largest sampled v_x so far) and the last ΔT of ``mean_win_rate`` (Eq 10's
    (1/N) Σ m_i/n_i over the active tasks played that iteration) are kept. The stage advances
    when, with a full window gathered in the current stage,

    - the mean of those ΔT win rates (iterations without matchups skipped) exceeds c, and
    - (max_vx[t] − max_vx[t − ΔT]) / ΔT < ε (m/s per iteration).

    The window is averaged because one iteration's win rate rests on a few matchups per task.
    Advancing clears the window: each stage must show its own ΔT iterations of saturation.
    """

    name = "staged"

    def __init__(self, stages, *, win_rate: float, window: int, epsilon: float, seed: int, device):
        super().__init__(stages, seed=seed, device=device)
        self.win_rate, self.window, self.epsilon = float(win_rate), int(window), float(epsilon)
        self._win_hist: deque[float] = deque(maxlen=self.window)
        self._vmax_hist: deque[float] = deque(maxlen=self.window + 1)

    def saturated(self) -> tuple[bool, bool]:
        """The two Eq 10 conditions on the current window: (win rate > c, v_max growth < ε)."""
        if len(self._vmax_hist) <= self.window:
            return False, False
        rates = [w for w in self._win_hist if not math.isnan(w)]
        wins_ok = bool(rates) and sum(rates) / len(rates) > self.win_rate
        growth = (self._vmax_hist[-1] - self._vmax_hist[0]) / self.window
        return wins_ok, math.isfinite(growth) and growth < self.epsilon

    def step(self, summary: Mapping[str, Tensor]) -> bool:
        # One host sync per iteration: the stage decides the next resets' masses.
        self._win_hist.append(_as_float(summary["mean_win_rate"]))
        self._vmax_hist.append(_as_float(summary["max_vx"]))
        if self._stage + 1 >= self.num_stages or not all(self.saturated()):
            return False
        self._set_stage(self._stage + 1)
        self._win_hist.clear()
        self._vmax_hist.clear()
        return True

    def state_dict(self) -> dict[str, Any]:
        return {
            **super().state_dict(),
            "win_history": list(self._win_hist),
            "vmax_history": list(self._vmax_hist),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self._win_hist = deque(map(float, state["win_history"]), maxlen=self.window)
        self._vmax_hist = deque(map(float, state["vmax_history"]), maxlen=self.window + 1)


class FixedPayload(PayloadCurriculum):
    """One range for the whole run, mass uniform inside it."""

    name = "fixed"

    def __init__(self, mass_range: Sequence[float], *, seed: int, device):
        super().__init__([([mass_range], [1.0])], seed=seed, device=device)


class NoPayload(PayloadCurriculum):
    """Zero payload mass (the payload body stays welded on, massless)."""

    name = "none"

    def __init__(self, *, seed: int, device):
        super().__init__([([[0.0, 0.0]], [1.0])], seed=seed, device=device)

    def sample(self, n: int) -> Tensor:
        return torch.zeros(n, dtype=torch.float32, device=self.device)
