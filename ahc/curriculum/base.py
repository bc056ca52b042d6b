"""The velocity-curriculum API shared by ``elo``, ``grid`` and ``uniform`` (docs/design.md §2–3).

The environment samples commands with :meth:`VelocityCurriculum.sample` at every command
resample, reports finished segments (matchups) with :meth:`~VelocityCurriculum.record`, and
the trainer calls :meth:`~VelocityCurriculum.update` once per iteration. Everything stays on
the curriculum's device; ``record`` and ``sample`` never synchronise with the host.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import torch
from torch import Tensor

from ahc import distributed
from ahc.curriculum.command_grid import CommandGrid
from ahc.generators import generator_state, load_generator_state, make_generator
from ahc.inplace import load_into

STATE_VERSION = 1


@dataclasses.dataclass(frozen=True)
class _Persistent:
    """One tensor of a curriculum's state (see :meth:`VelocityCurriculum._persist`)."""

    tensor: Tensor
    ranks: str | None = None
    fingerprint: bool = False
    optional: bool = False


def _ranked_sum(t: Tensor) -> Tensor:
    """Σ_i i·t_i (float64, i from 1): moves when any element changes, not only the total."""
    t = t.double().reshape(-1)
    return (t * torch.arange(1, t.numel() + 1, dtype=torch.float64, device=t.device)).sum()


def categorical(probs: Tensor, u: Tensor) -> Tensor:
    """Draws (long) from the categorical ``probs``, one per uniform in ``u`` ([0, 1)), by
    inverting its CDF.

    Unlike ``torch.multinomial`` it has no data-dependent host checks, so it can be captured
    in a CUDA graph; cells of probability 0 are never drawn. It draws no random numbers of its
    own, so that a caller can compile it.
    """
    cdf = probs.cumsum(0)
    # u·total may round up to the total: cap at the last cell of positive probability (argmax
    # of the CDF is the first index reaching the total).
    return torch.minimum(torch.searchsorted(cdf, u * cdf[-1], right=True), cdf.argmax())


class VelocityCurriculum:
    """Common state and API of the (v_x, ω_z) curricula.

    Subclasses define :meth:`_probabilities` (the sampling distribution over cells) and
    :meth:`_apply_batch` (what one iteration's matchups do to their state).

    Tensors held (all on ``device``): ``active`` (n_cells,) bool, this iteration's batch
    ``_wins``/``_games`` (n_cells,) float64 (the policy's wins and the matchups per cell), the
    last finished batch, sampled-cell counts (this iteration, last iteration, all time) and the
    running ``max_vx``.
    """

    name = "base"

    def __init__(self, grid: CommandGrid, *, seed: int, device: torch.device | str):
        self.grid = grid
        self.device = torch.device(device)
        if grid.device != self.device:
            raise ValueError(f"grid is on {grid.device}, curriculum on {self.device}")
        self.seed = int(seed)
        self.generator = make_generator(seed, self.device)
        c = grid.n_cells
        zeros = lambda: torch.zeros(c, dtype=torch.float64, device=self.device)  # noqa: E731
        # Every persistent tensor, declared once under its checkpoint key (:meth:`_persist`):
        # state_dict, load_state_dict, reduce_ and fingerprint walk this table.
        self._persistent: dict[str, _Persistent] = {}
        self.active = self._persist("active", grid.initial_active.clone(), fingerprint=True)
        self._wins = self._persist("wins", zeros(), ranks="sum")
        self._games = self._persist("games", zeros(), ranks="sum")
        self._last_wins = self._persist("last_wins", zeros())
        self._last_games = self._persist("last_games", zeros())
        self._sampled = self._persist("sampled", zeros(), ranks="sum")
        self._last_sampled = self._persist("last_sampled", zeros())
        self._sampled_total = self._persist("sampled_total", zeros())
        self._max_vx = self._persist(
            "max_vx", torch.tensor(-math.inf, dtype=torch.float64, device=self.device), ranks="max"
        )
        self._nan = torch.tensor(math.nan, dtype=torch.float64, device=self.device)
        self.iteration = 0
        # The sampling distribution lives in one persistent buffer refreshed in place: a
        # captured CUDA graph (the training step on a GPU) reads it by address.
        self._probs = torch.zeros(c, dtype=torch.float64, device=self.device)
        self._probs_stale = True

    def _persist(
        self,
        key: str,
        tensor: Tensor,
        *,
        ranks: str | None = None,
        fingerprint: bool = False,
        optional: bool = False,
    ) -> Tensor:
        """Declare ``tensor`` part of the state, saved and loaded under ``key``; returns it.

        It must then be updated in place only (``copy_``, in-place ops), never reassigned: a
        captured CUDA graph reads it by address, and the table holds this very tensor.
        ``ranks``: ``"sum"`` or ``"max"``, a per-rank count of this iteration that
        :meth:`reduce_` combines over data-parallel ranks (None: the same on every rank).
        ``fingerprint``: shared state that :meth:`fingerprint` covers. ``optional``: checkpoints
        written before it existed lack it (it keeps its initial value).
        """
        self._persistent[key] = _Persistent(tensor, ranks, fingerprint, optional)
        return tensor

    def _declared(self, **match) -> list[Tensor]:
        """The persistent tensors whose declaration has these values (e.g. ``ranks="sum"``)."""
        return [
            p.tensor for p in self._persistent.values() if all(getattr(p, k) == v for k, v in match.items())
        ]

    # --- hooks -----------------------------------------------------------------------------

    def _probabilities(self) -> Tensor:
        raise NotImplementedError

    def _apply_batch(self, wins: Tensor, games: Tensor) -> dict[str, Tensor]:
        raise NotImplementedError

    def _snapshot_extra(self) -> dict[str, Tensor]:
        return {}

    @property
    def policy_rating(self) -> Tensor:
        """The policy's Elo rating; nan for curricula without ratings."""
        return self._nan.clone()

    # --- API -------------------------------------------------------------------------------

    def probabilities(self) -> Tensor:
        """(n_cells,) float64 sampling probability of each cell (zero outside the active set).

        Cached until the next :meth:`update`; treat it as read-only.
        """
        if self._probs_stale:
            self._probs.copy_(self._probabilities())
            self._probs_stale = False
        return self._probs

    def sample(self, n: int, mask: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """Draw ``n`` commands: ``(cell_idx (n,) long, cmd (n, 3) float32 [v_x, v_y, ω_z])``.

        A cell with probability :meth:`probabilities`, then a command uniform inside it and v_y
        uniform in ``commands.vy_range``. ``mask`` (n,) bool, optional, names the draws that are
        used (the envs that start a segment): only those count in the sampling statistics (Fig 3
        histograms, ``max_vx``), so a caller can draw for every env without boolean indexing,
        which would synchronise on CUDA.
        """
        if n == 0:
            empty = torch.empty(0, dtype=torch.long, device=self.device)
            return empty, torch.empty((0, 3), dtype=torch.float32, device=self.device)
        return self.pick(self.draw(n), mask)

    def draw(self, n: int) -> tuple[Tensor, Tensor]:
        """:meth:`sample`'s random numbers for ``n`` commands, uniform in [0, 1): the cells'
        (n,) and the in-cell (n, 3). Apart from :meth:`pick`, which a caller can then compile."""
        u_cell = torch.rand(n, dtype=self._probs.dtype, device=self.device, generator=self.generator)
        return u_cell, torch.rand((n, 3), generator=self.generator, device=self.device)

    def pick(self, draws: tuple[Tensor, Tensor], mask: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """:meth:`sample` from :meth:`draw`'s numbers (the same commands and statistics)."""
        u_cell, u_cmd = draws
        n = u_cell.shape[0]
        cell_idx = categorical(self.probabilities(), u_cell)
        cmd = self.grid.in_cells(cell_idx, u_cmd)
        used = torch.ones(n, dtype=torch.float64, device=self.device)
        vx = cmd[:, 0].double()
        if mask is not None:
            used = mask.to(device=self.device, dtype=torch.float64)
            vx = torch.where(mask.to(self.device), vx, torch.full_like(vx, -math.inf))
        self._sampled.index_add_(0, cell_idx, used)
        torch.maximum(self._max_vx, vx.max(), out=self._max_vx)
        return cell_idx, cmd

    def record(self, cell_idx: Tensor, success: Tensor, mask: Tensor | None = None) -> None:
        """Add finished matchups to this iteration's batch (tensor ops only, no host sync).

        ``cell_idx`` (n,) long: the cell each segment was sampled from; ``success`` (n,) bool:
        the gate's verdict (Eqs 11–12). ``mask`` (n,) bool, optional, keeps only the entries
        that really finished, so a caller can pass every env without boolean indexing (which
        would synchronise on CUDA). Callable any number of times per iteration.
        """
        weight = torch.ones(cell_idx.shape[0], dtype=torch.float64, device=self.device)
        if mask is not None:
            weight = weight * mask.to(device=self.device, dtype=torch.float64)
        cell_idx = cell_idx.to(self.device)
        self._games.index_add_(0, cell_idx, weight)
        self._wins.index_add_(0, cell_idx, weight * success.to(device=self.device, dtype=torch.float64))

    def update(self) -> dict[str, Tensor]:
        """Once per training iteration: apply this iteration's matchups, then clear the batch."""
        out = self._apply_batch(self._wins, self._games)
        # In place: record() and sample() may run inside a captured graph holding these addresses.
        for last, batch in ((self._last_wins, self._wins), (self._last_games, self._games),
                            (self._last_sampled, self._sampled)):  # fmt: skip
            last.copy_(batch)
            batch.zero_()
        self._sampled_total += self._last_sampled
        self.iteration += 1
        self._refresh_probabilities()
        out["matchups"] = self._last_games.sum()
        return out

    def reduce_(self) -> None:
        """Data-parallel training, before :meth:`update`: this iteration's counts (wins, games
        and samples per cell, float64: exact) summed over ranks and the largest sampled v_x
        taken, in place; a no-op in one process.

        Everything else is computed from these in ``update()`` (ratings, weights, active set,
        sampling distribution, summary) or is identical on every rank by construction, and so is
        the payload curriculum, which steps from ``summary()`` and ``last_batch()``: every rank
        then holds the same state, and nothing more is communicated.
        """
        distributed.sum_in_place_(self._declared(ranks="sum"))
        for t in self._declared(ranks="max"):
            distributed.all_reduce_max_(t)

    def fingerprint(self) -> Tensor:
        """A float64 vector that changes with the state every rank must share: the sampling
        distribution, the active set and the ratings or weights (compared between ranks)."""
        probs = self.probabilities().double()
        parts = [probs.sum(), _ranked_sum(probs), *map(_ranked_sum, self._declared(fingerprint=True))]
        return torch.stack(parts)

    def last_batch(self) -> dict[str, Tensor]:
        """The last update's per-task ``wins`` and ``games`` and the ``active`` set (n_cells,),
        read-only views: what the payload curriculum's saturation test smooths over time."""
        return {"wins": self._last_wins, "games": self._last_games, "active": self.active}

    def mean_win_rate(self) -> Tensor:
        """Eq 10's (1/N) Σ m_i / n_i over the active tasks played in the last update (nan if none)."""
        played = self.active & (self._last_games > 0)
        rate = self._last_wins / self._last_games.clamp(min=1)
        n = played.sum()
        total = torch.where(played, rate, torch.zeros_like(rate)).sum()
        return torch.where(n > 0, total / n.clamp(min=1), torch.full_like(total, math.nan))

    def summary(self) -> dict[str, Tensor]:
        """Scalar tensors for logging (no host sync): active area (cells × cell area, m/s·rad/s),
        policy rating (nan unless elo), Eq 10's mean win rate, largest sampled v_x so far."""
        n_active = self.active.sum()
        return {
            "active_area": n_active.double() * self.grid.cell_area,
            "active_cells": n_active,
            "policy_rating": self.policy_rating,
            "mean_win_rate": self.mean_win_rate(),
            "max_vx": self._max_vx.clone(),
        }

    def snapshot(self) -> dict[str, Any]:
        """Host copy of the curriculum for periodic snapshots (Fig 3, Fig 7).

        Cell tensors are laid out (n_vx, n_wz); ``vx_counts_iteration`` is the histogram of the
        last iteration's samples over the grid's v_x columns, ``vx_counts_total`` its running
        sum (differences of two snapshots give any window's histogram).
        """
        g = self.grid
        shape = (g.n_vx, g.n_wz)
        probs = self.probabilities()
        snap = {
            "name": self.name,
            "iteration": self.iteration,
            "vx_edges": g.vx_edges.cpu(),
            "wz_edges": g.wz_edges.cpu(),
            "active": self.active.reshape(shape).cpu(),
            "probabilities": probs.reshape(shape).cpu(),
            "vx_marginal": probs.reshape(shape).sum(1).cpu(),
            "vx_counts_iteration": self._last_sampled.reshape(shape).sum(1).cpu(),
            "vx_counts_total": self._sampled_total.reshape(shape).sum(1).cpu(),
            "wins": self._last_wins.reshape(shape).cpu(),
            "games": self._last_games.reshape(shape).cpu(),
        }
        snap.update(
            {
                k: v.reshape(shape).cpu() if v.numel() == g.n_cells else v.cpu()
                for k, v in self._snapshot_extra().items()
            }
        )
        snap.update({k: v.cpu() for k, v in self.summary().items()})
        return snap

    # --- persistence -------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Plain tensors and Python values (``torch.load(weights_only=True)`` reads it back)."""
        g = self.grid
        return {
            "version": STATE_VERSION,
            "name": self.name,
            "grid_shape": [g.n_vx, g.n_wz],
            "iteration": self.iteration,
            "generator": generator_state(self.generator),
            **{k: p.tensor.clone() for k, p in self._persistent.items()},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        g = self.grid
        if state.get("name") != self.name:
            raise ValueError(
                f"curriculum state is for {state.get('name')!r}, this curriculum is {self.name!r}"
            )
        if list(state.get("grid_shape", [])) != [g.n_vx, g.n_wz]:
            raise ValueError(
                f"curriculum state has a {state.get('grid_shape')} grid, config has [{g.n_vx}, {g.n_wz}]"
            )
        self.iteration = int(state["iteration"])
        load_generator_state(self.generator, state["generator"], self.seed + self.iteration)
        for key, p in self._persistent.items():
            if key in state or not p.optional:
                load_into(p.tensor, state[key], f"curriculum state {key!r}")
        self._refresh_probabilities()

    def _refresh_probabilities(self) -> None:
        """Recompute the sampling distribution now (after the state it depends on changed)."""
        self._probs_stale = True
        self.probabilities()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.grid!r}, device={self.device})"
