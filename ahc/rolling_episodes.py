"""The training log's rolling episode means (rsl_rl's reward buffer)."""

from __future__ import annotations

import collections
import math


class RollingEpisodes:
    """Mean return and length of the last ``window`` finished episodes (rsl_rl's reward buffer),
    from each iteration's episode totals: a number, not NaN, once any episode has ended, and
    steadier than one iteration's handful of episodes. Its window is in the checkpoint."""

    def __init__(self, window: int):
        self.window = window
        self._iterations: collections.deque[tuple[float, float, float]] = collections.deque()

    def add(self, row: dict[str, float]) -> dict[str, float]:
        """Take an iteration's row; returns ``mean_reward`` and ``mean_episode_length``."""
        n = float(row["episodes"])
        if n > 0:
            self._iterations.append((n, row["episode_return"] * n, row["episode_length"] * n))
            # Keep the newest iterations that hold at least `window` episodes.
            while len(self._iterations) > 1 and self._count() - self._iterations[0][0] >= self.window:
                self._iterations.popleft()
        count = self._count()
        if count == 0:
            return {"mean_reward": math.nan, "mean_episode_length": math.nan}
        return {
            "mean_reward": sum(r for _, r, _ in self._iterations) / count,
            "mean_episode_length": sum(ln for _, _, ln in self._iterations) / count,
        }

    def _count(self) -> float:
        return sum(n for n, _, _ in self._iterations)

    def state_dict(self) -> list[tuple[float, float, float]]:
        return list(self._iterations)

    def load_state_dict(self, state: list[tuple[float, float, float]]) -> None:
        self._iterations = collections.deque((float(n), float(r), float(ln)) for n, r, ln in state)
