"""A step run eagerly a few times on a side stream, then recorded once as a CUDA graph and replayed.

What the collection step (:mod:`ahc.rl.rollout`) and the PPO minibatch step (:mod:`ahc.rl.ppo`)
share: lazy allocations (gradients, optimiser moments, cuBLAS workspaces, compiled kernels)
happen in the eager warm-up steps on the stream the graph is then recorded on, never inside the
capture. The caller owns the graph's static inputs (it copies each call's inputs into them before
:meth:`CapturedStep.replay`) and decides what a failed recording means.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import torch


class CapturedStep:
    """``warm_up(fn)`` while :attr:`warming`, then ``record(fn)`` once, then ``replay()``.

    :attr:`outputs` holds what ``fn`` returned while recorded: the graph's own tensors, which each
    replay overwrites.
    """

    def __init__(self, device: torch.device | str, warmup: int):
        self.device = torch.device(device)
        self.warmup = int(warmup)
        self.stream = torch.cuda.Stream(self.device)
        self.graph: torch.cuda.CUDAGraph | None = None
        self.outputs: Any = None
        self._warm = 0

    @property
    def recorded(self) -> bool:
        return self.graph is not None

    @property
    def warming(self) -> bool:
        """Whether the next call is still an eager warm-up step."""
        return self._warm < self.warmup

    def on_side_stream(self, fn: Callable[[], Any]) -> Any:
        """``fn()`` on the recording stream, ordered after and before the current stream's work."""
        current = torch.cuda.current_stream(self.device)
        self.stream.wait_stream(current)
        try:
            with torch.cuda.stream(self.stream):
                return fn()
        finally:
            current.wait_stream(self.stream)

    def warm_up(self, fn: Callable[[], Any]) -> Any:
        """One eager warm-up step: ``fn()`` on the recording stream."""
        self._warm += 1
        return self.on_side_stream(fn)

    def record(
        self,
        fn: Callable[[], Any],
        *,
        generators: Iterable[torch.Generator] = (),
        capture_error_mode: str = "global",
    ) -> None:
        """Record ``fn()`` (nothing runs); raises what the recording raised and stays unrecorded.

        ``generators``: the CUDA generators ``fn`` draws from, registered so that every replay
        draws fresh numbers.
        """
        graph = torch.cuda.CUDAGraph()

        def capture():
            for g in generators:
                if g.device.type == "cuda":
                    graph.register_generator_state(g)
            torch.cuda.synchronize(self.device)
            with torch.cuda.graph(graph, stream=self.stream, capture_error_mode=capture_error_mode):
                return fn()

        self.outputs = self.on_side_stream(capture)
        self.graph = graph

    def replay(self) -> None:
        assert self.graph is not None, "replay() before record()"
        self.graph.replay()

    def drop(self) -> None:
        """Forget the recording (its inputs moved); the next call records again, without warm-up."""
        self.graph = self.outputs = None
