"""Payload curricula (paper §III-B, Table I, Eq 10): ``staged``, ``fixed`` and ``none``.

API: ``sample(n) -> (n,) float32`` masses in kg (one per reset env), ``step(summary, batch)
-> bool`` once per iteration with the velocity curriculum's :meth:`summary` and
:meth:`last_batch`, ``status()`` (the saturation figures, for logging), the 1-based ``stage``
property, ``state_dict()`` / ``load_state_dict()``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torch import Tensor

from ahc.curriculum.base import categorical
from ahc.curriculum.options import STAGE_STATISTICS
from ahc.generators import generator_state, load_generator_state, make_generator


def _as_float(x: Tensor | float) -> float:
    return float(x.item()) if isinstance(x, Tensor) else float(x)


def smoothed_win_rate(wins: Tensor, games: Tensor, active: Tensor, statistic: str, window: int) -> Tensor:
    """Eq 10's (1/N) Σ m_i/n_i over decayed per-task counts (``StagedPayload``'s ``smoothed``
    and ``won`` statistics; 0-d, nan where no task counts).

    ``smoothed``: N the active tasks ever played. ``won``: N the active tasks won at least once
    in the window, m_i >= (1 − 1/ΔT)^ΔT, a single win ΔT iterations ago (``window`` ΔT).
    """
    counted = active & (games > 0)
    if statistic == "won":
        counted = counted & (wins >= (1.0 - 1.0 / window) ** window)
    rate = wins / games.clamp(min=torch.finfo(torch.float64).tiny)
    n = counted.sum()
    mean = torch.where(counted, rate, 0.0).sum() / n.clamp(min=1)
    return torch.where(n > 0, mean, math.nan)


class PayloadCurriculum:
    """A mixture of payload ranges per stage, mass uniform inside the drawn range."""

    name = "base"

    def __init__(
        self, stages: Sequence[tuple[Sequence[Sequence[float]], Sequence[float]]], *, seed: int, device
    ):
        self.device = torch.device(device)
        self.seed = int(seed)
        self.generator = make_generator(seed, self.device)
        f64: dict[str, Any] = dict(dtype=torch.float64, device=self.device)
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

    def fingerprint(self) -> Tensor:
        """(1,) float64: the stage, the state every data-parallel rank must share (each steps
        from the same synchronised velocity summary, so it is compared, never communicated)."""
        return torch.tensor([float(self.stage)], dtype=torch.float64, device=self.device)

    def ranges(self, stage: int | None = None) -> tuple[Tensor, Tensor]:
        """(ranges (k, 2), weights (k,)) of a 1-based stage (default: the current one)."""
        i = self._stage if stage is None else stage - 1
        return self._ranges[i], self._weights[i]

    def sample(self, n: int) -> Tensor:
        """(n,) float32 payload masses (kg): a range with its stage weight, then uniform in it."""
        if n == 0:
            return torch.empty(0, dtype=torch.float32, device=self.device)
        return self.pick(self.draw(n))

    def draw(self, n: int) -> Tensor:
        """:meth:`sample`'s random numbers for ``n`` masses, uniform in [0, 1): (n, 2), the range's
        and the mass's. Apart from :meth:`pick`, which a caller can then compile."""
        f64: dict[str, Any] = dict(dtype=torch.float64, device=self.device)
        u_range = torch.rand(n, generator=self.generator, **f64)
        return torch.stack([u_range, torch.rand(n, generator=self.generator, **f64)], 1)

    def pick(self, draws: Tensor) -> Tensor:
        """:meth:`sample` from :meth:`draw`'s numbers."""
        i = categorical(self._cur_weights, draws[:, 0])
        lo, hi = self._cur_ranges[i, 0], self._cur_ranges[i, 1]
        return (lo + draws[:, 1] * (hi - lo)).float()

    def step(self, summary: Mapping[str, Tensor], batch: Mapping[str, Tensor] | None = None) -> bool:
        """Once per iteration; True when the stage advanced. Only ``staged`` ever advances."""
        return False

    def status(self) -> dict[str, float]:
        """The saturation test's current figures, for logging (nan where there is no test)."""
        return {"payload_win_stat": math.nan, "payload_vmax_growth": math.nan}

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

    After each iteration's :meth:`step` the last ΔT + 1 values of ``max_vx`` (largest sampled
    v_x so far) are kept. The stage advances when, with ΔT iterations gathered in the current
    stage, both hold:

    - the win-rate statistic exceeds c, and
    - (max_vx[t] − max_vx[t − ΔT]) / ΔT < ε (m/s per iteration).

    The win-rate statistic is ``statistic``:

    - ``smoothed`` (default): Eq 10's (1/N) Σ m_i/n_i with each task's m_i, n_i summed over
      past iterations with weight (1 − 1/ΔT)^age, N the active tasks ever played. A task that
      PFSP stops sampling (mastered) keeps the win rate it was last measured at, so the
      statistic covers the whole active area whatever the matchups per iteration.
    - ``won``: as ``smoothed``, N the active tasks won at least once in the window (decayed
      win count >= (1 − 1/ΔT)^ΔT). Neighbour expansion opens a ring of cells around every win
      that a robot at its limit never wins; the ring is the frontier, which saturation leaves
      unmastered, and its share of the active set grows as the robot's reach shrinks.
    - ``eq10``: the literal batch statistic, (1/N) Σ m_i/n_i over the active tasks played in
      one iteration, averaged over the ΔT iterations of the window. Under PFSP most of a
      batch's tasks are the few the policy cannot yet win, each met a few times, so at 8192
      envs it sits far below the policy's real win rate (docs/history.md, "Payload statistic").

    Advancing clears the ΔT window (each stage shows its own ΔT iterations of saturation); the
    smoothed per-task counts carry over, decaying, since the tasks are the same.
    """

    name = "staged"

    def __init__(
        self,
        stages,
        *,
        win_rate: float,
        window: int,
        epsilon: float,
        statistic: str = "smoothed",
        num_tasks: int,
        seed: int,
        device,
    ):
        super().__init__(stages, seed=seed, device=device)
        if statistic not in STAGE_STATISTICS:
            raise ValueError(f"statistic={statistic!r}: must be one of {', '.join(STAGE_STATISTICS)}")
        self.win_rate, self.window, self.epsilon = float(win_rate), int(window), float(epsilon)
        self.statistic = statistic
        self._win_hist: deque[float] = deque(maxlen=self.window)
        self._vmax_hist: deque[float] = deque(maxlen=self.window + 1)
        # Smoothed per-task wins and games, one per grid cell, allocated up front and changed in
        # place: a CUDA graph recorded around the step sees the same storage for the whole run.
        self._task_wins = torch.zeros(int(num_tasks), dtype=torch.float64, device=self.device)
        self._task_games = torch.zeros_like(self._task_wins)
        self._held = math.nan

    def saturated(self) -> tuple[bool, bool]:
        """The two Eq 10 conditions on the current window: (win rate > c, v_max growth < ε)."""
        if len(self._vmax_hist) <= self.window:
            return False, False
        stat = self.win_statistic()
        growth = self.vmax_growth()
        return stat > self.win_rate, math.isfinite(growth) and growth < self.epsilon

    def win_statistic(self) -> float:
        """The win-rate side of Eq 10 as ``statistic`` defines it (nan before any matchup)."""
        if self.statistic != "eq10":
            return self._held
        rates = [w for w in self._win_hist if not math.isnan(w)]
        return sum(rates) / len(rates) if rates else math.nan

    def vmax_growth(self) -> float:
        """(max_vx[t] − max_vx[t − k]) / k over the k <= ΔT iterations gathered (nan before 2)."""
        if len(self._vmax_hist) < 2:
            return math.nan
        return (self._vmax_hist[-1] - self._vmax_hist[0]) / (len(self._vmax_hist) - 1)

    def status(self) -> dict[str, float]:
        return {"payload_win_stat": self.win_statistic(), "payload_vmax_growth": self.vmax_growth()}

    def _smooth(self, batch: Mapping[str, Tensor]) -> None:
        wins, games = batch["wins"].double(), batch["games"].double()
        if wins.shape != self._task_wins.shape:
            raise ValueError(
                f"a batch of {wins.numel()} tasks; this payload curriculum counts {self._task_wins.numel()}"
            )
        keep = 1.0 - 1.0 / self.window
        self._task_wins.mul_(keep).add_(wins)
        self._task_games.mul_(keep).add_(games)
        self._held = float(
            smoothed_win_rate(self._task_wins, self._task_games, batch["active"], self.statistic, self.window)
        )  # one host sync

    def step(self, summary: Mapping[str, Tensor], batch: Mapping[str, Tensor] | None = None) -> bool:
        """``summary``: the velocity curriculum's (``max_vx``, ``mean_win_rate``); ``batch``:
        its :meth:`~ahc.curriculum.base.VelocityCurriculum.last_batch` (per-task wins, games and
        the active set), which the ``smoothed`` statistic needs."""
        # A few host syncs per iteration: the stage decides the next resets' masses.
        if self.statistic != "eq10":
            if batch is None:
                raise ValueError(
                    f"the {self.statistic} win-rate statistic needs the velocity curriculum's last batch"
                )
            self._smooth(batch)
        self._win_hist.append(_as_float(summary["mean_win_rate"]))
        self._vmax_hist.append(_as_float(summary["max_vx"]))
        if self._stage + 1 >= self.num_stages or not all(self.saturated()):
            return False
        self._set_stage(self._stage + 1)
        self._win_hist.clear()
        self._vmax_hist.clear()
        return True

    def state_dict(self) -> dict[str, Any]:
        state = {
            **super().state_dict(),
            "win_history": list(self._win_hist),
            "vmax_history": list(self._vmax_hist),
            "held": self._held,
        }
        state["task_wins"] = self._task_wins.clone()
        state["task_games"] = self._task_games.clone()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        super().load_state_dict(state)
        self._win_hist = deque(map(float, state["win_history"]), maxlen=self.window)
        self._vmax_hist = deque(map(float, state["vmax_history"]), maxlen=self.window + 1)
        self._held = float(state.get("held", math.nan))
        wins, games = state.get("task_wins"), state.get("task_games")
        if wins is not None and wins.shape != self._task_wins.shape:
            raise ValueError(
                f"payload state counts {wins.numel()} tasks, this grid has {self._task_wins.numel()}"
            )
        # In place: the tensors keep the storage a recorded graph may hold.
        for mine, saved in ((self._task_wins, wins), (self._task_games, games)):
            if saved is None:  # a checkpoint of the eq10 statistic
                mine.zero_()
            else:
                mine.copy_(saved)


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

    def draw(self, n: int) -> Tensor:
        return torch.empty(n, 0, dtype=torch.float64, device=self.device)  # nothing to draw

    def pick(self, draws: Tensor) -> Tensor:
        return torch.zeros(draws.shape[0], dtype=torch.float32, device=self.device)
