"""Progress display: a rich bar on a terminal, plain log lines otherwise (CI, Slurm, pipes)."""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rich.progress import Progress as RichProgress

log = logging.getLogger("ahc")


class Progress:
    """``with Progress(total, "train") as p: p.update(i, {"reward": …})``.

    On a terminal, a rich bar with the ``info`` given to :meth:`update`; otherwise one log line every
    ``log_every`` updates (and at the end). Console log handlers are quieted while the bar is
    live so that log lines (still written to train.log) do not tear it.
    """

    def __init__(
        self,
        total: int,
        description: str,
        *,
        start: int = 0,
        log_every: int = 10,
        force_plain: bool = False,
    ):
        self.total, self.description, self.start = total, description, start
        self.log_every = max(1, log_every)
        self.live = sys.stdout.isatty() and not force_plain
        self._bar: RichProgress | None = None
        self._quieted: list[tuple[logging.Handler, int]] = []
        self._t0 = time.perf_counter()

    def __enter__(self) -> Progress:
        if self.live:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
            from rich.progress import Progress as RichProgress

            self._bar = RichProgress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("eta"),
                TimeRemainingColumn(),
                TextColumn("{task.fields[info]}"),
            )
            self._bar.start()
            self._task = self._bar.add_task(self.description, total=self.total, completed=self.start, info="")
            for h in logging.getLogger().handlers:
                if isinstance(h, logging.StreamHandler) and not isinstance(h, logging.FileHandler):
                    self._quieted.append((h, h.level))
                    h.setLevel(logging.WARNING)
        return self

    def update(self, done: int, info: Mapping[str, float | str]) -> None:
        text = "  ".join(f"{k} {_short(v)}" for k, v in info.items())
        if self._bar is not None:
            self._bar.update(self._task, completed=done, info=text)
            if done % self.log_every == 0 or done == self.total:
                log.info("%s %d/%d  %s", self.description, done, self.total, text)
        elif done % self.log_every == 0 or done == self.total:
            log.info("%s %d/%d  %s", self.description, done, self.total, text)
            if not logging.getLogger().handlers:
                print(f"{self.description} {done}/{self.total}  {text}", flush=True)

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.stop()
        for h, level in self._quieted:
            h.setLevel(level)


class Silent:
    """A progress display that shows nothing (what ranks > 0 of a data-parallel run use)."""

    def __enter__(self) -> Silent:
        return self

    def __exit__(self, *exc) -> None:
        pass

    def update(self, done: int, info) -> None:
        pass


def _short(v) -> str:
    if isinstance(v, float):
        a = abs(v)
        if a != a:
            return "nan"
        if a >= 1e4:
            return f"{v / 1e3:.0f}k"
        if a >= 100:
            return f"{v:.0f}"
        return f"{v:.3g}"
    return str(v)
