"""Durations of the consecutive phases of one training iteration, as the device ran them."""

from __future__ import annotations

import time
from itertools import pairwise

import torch


class PhaseClock:
    """``clock.start(); …; clock.mark(); …; clock.mark(); clock.durations()`` (seconds).

    Nothing synchronises within an iteration on CUDA, so the host runs ahead of the GPU and a host
    clock would book a phase's GPU work to whichever later phase first waits for it
    (docs/benchmarks.md, "Training end to end"). On CUDA the marks are timing events recorded on the
    current stream, read once, when :meth:`durations` waits for the last; elsewhere they are
    ``time.perf_counter`` readings.
    """

    def __init__(self, device: torch.device | str):
        self.device = torch.device(device)
        self.cuda = self.device.type == "cuda"
        self._marks: list = []

    def _now(self):
        if not self.cuda:
            return time.perf_counter()
        event = torch.cuda.Event(enable_timing=True)
        event.record(torch.cuda.current_stream(self.device))
        return event

    def start(self) -> None:
        self._marks = [self._now()]

    def mark(self) -> None:
        if not self._marks:
            raise RuntimeError("PhaseClock.mark() before start()")
        self._marks.append(self._now())

    def durations(self) -> list[float]:
        """One duration per :meth:`mark` since :meth:`start`; on CUDA, waits for the last mark."""
        if not self.cuda:
            return [b - a for a, b in pairwise(self._marks)]
        self._marks[-1].synchronize()
        return [a.elapsed_time(b) / 1e3 for a, b in pairwise(self._marks)]
