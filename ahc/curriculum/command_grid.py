"""The (v_x, ω_z) command grid whose cells are the curricula's tasks (paper §III-A; docs/design.md §2).

Cells are indexed row-major, ``idx = i_vx * n_wz + i_wz``, so a reshape to ``(n_vx, n_wz)``
gives the grid as a picture and a sum over the last axis the marginal over v_x (Fig 3).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

from ahc.curriculum.options import WHOLE_CELLS_RTOL, cells_along


@dataclass(frozen=True)
class GridSpec:
    """Limits and resolution of the command grid (``cfg.commands``)."""

    vx_limits: tuple[float, float]
    wz_limits: tuple[float, float]
    resolution: tuple[float, float]
    initial_vx: tuple[float, float]
    initial_wz: tuple[float, float]
    vy_range: tuple[float, float]

    @classmethod
    def from_cfg(cls, commands) -> GridSpec:
        def pair(key: str) -> tuple[float, float]:
            lo, hi = (float(x) for x in commands[key])
            return lo, hi

        return cls(
            vx_limits=pair("vx_limits"),
            wz_limits=pair("wz_limits"),
            resolution=pair("resolution"),
            initial_vx=pair("initial_vx"),
            initial_wz=pair("initial_wz"),
            vy_range=pair("vy_range"),
        )


class CommandGrid:
    """Cells, centres, 8-neighbourhoods and in-cell sampling of the (v_x, ω_z) grid.

    Immutable geometry: every tensor lives on ``device`` and nothing here is random:
    :meth:`in_cells` maps uniforms its caller drew onto the cells.
    """

    def __init__(self, spec: GridSpec, device: torch.device | str = "cpu"):
        self.spec = spec
        self.device = torch.device(device)
        (vx_lo, vx_hi), (wz_lo, wz_hi) = spec.vx_limits, spec.wz_limits
        self.res_vx, self.res_wz = spec.resolution
        self.n_vx = cells_along(vx_lo, vx_hi, self.res_vx)
        self.n_wz = cells_along(wz_lo, wz_hi, self.res_wz)
        self.n_cells = self.n_vx * self.n_wz
        self.cell_area = self.res_vx * self.res_wz

        f64: dict[str, Any] = dict(dtype=torch.float64, device=self.device)
        self.vx_edges = vx_lo + self.res_vx * torch.arange(self.n_vx + 1, **f64)
        self.wz_edges = wz_lo + self.res_wz * torch.arange(self.n_wz + 1, **f64)
        vx_c = 0.5 * (self.vx_edges[:-1] + self.vx_edges[1:])
        wz_c = 0.5 * (self.wz_edges[:-1] + self.wz_edges[1:])
        self.vx_centres, self.wz_centres = vx_c, wz_c
        gx, gz = torch.meshgrid(vx_c, wz_c, indexing="ij")
        # (n_cells, 2) float64 [v_x, ω_z]: exact centres; a float32 copy for sampling.
        self.centres = torch.stack([gx.reshape(-1), gz.reshape(-1)], dim=1)
        self._centres32 = self.centres.float()
        # In-cell offsets [v_x, v_y, ω_z] = lo + u · span, built once (a host-to-device copy per
        # sample would synchronise on CUDA).
        vy_lo, vy_hi = spec.vy_range
        self._offset_lo = torch.tensor([-0.5 * self.res_vx, vy_lo, -0.5 * self.res_wz], device=self.device)
        self._offset_span = torch.tensor([self.res_vx, vy_hi - vy_lo, self.res_wz], device=self.device)

        ix = torch.arange(self.n_vx, device=self.device).repeat_interleave(self.n_wz)
        iz = torch.arange(self.n_wz, device=self.device).repeat(self.n_vx)
        self.ix, self.iz = ix, iz
        # 3×3 block around every cell, itself included; out-of-grid entries are masked so that
        # expansion can never leave the limits.
        d = torch.tensor([-1, 0, 1], device=self.device)
        dx, dz = torch.meshgrid(d, d, indexing="ij")
        nx = ix[:, None] + dx.reshape(1, -1)
        nz = iz[:, None] + dz.reshape(1, -1)
        inside = (nx >= 0) & (nx < self.n_vx) & (nz >= 0) & (nz < self.n_wz)
        self.block_mask = inside  # (n_cells, 9) bool
        self.block = torch.where(
            inside, nx * self.n_wz + nz, torch.arange(self.n_cells, device=self.device)[:, None]
        )

        self.initial_active = self.cells_with_centre_in(spec.initial_vx, spec.initial_wz)

    def cells_with_centre_in(self, vx: tuple[float, float], wz: tuple[float, float]) -> Tensor:
        """(n_cells,) bool: cells whose centre lies in the box (at least half of each side inside).

        A centre test rather than "fully inside" so that a box that cuts cells in half (e.g.
        |v_x| <= 1 on a grid with edges at ±0.75, ±1.25) still selects the cells it mostly covers.
        """
        tol = WHOLE_CELLS_RTOL * max(self.res_vx, self.res_wz)
        c = self.centres
        return (
            (c[:, 0] >= vx[0] - tol)
            & (c[:, 0] <= vx[1] + tol)
            & (c[:, 1] >= wz[0] - tol)
            & (c[:, 1] <= wz[1] + tol)
        )

    def neighbours(self, cell: int) -> list[int]:
        """The (up to 8) neighbours of one cell, for inspection and tests (not a hot path)."""
        row = self.block[cell][self.block_mask[cell]]
        return sorted(int(c) for c in row if int(c) != cell)

    def expand(self, seeds: Tensor) -> Tensor:
        """(n_cells,) bool: the seed cells and their 8-neighbours (Eq 1's neighbour rule).

        ``seeds`` is an (n_cells,) bool mask; vectorised as a scatter over the 3×3 blocks.
        """
        hit = (seeds[:, None] & self.block_mask).reshape(-1).to(torch.int32)
        count = torch.zeros(self.n_cells, dtype=torch.int32, device=self.device)
        return count.index_add_(0, self.block.reshape(-1), hit) > 0

    def cell_of(self, vx: Tensor, wz: Tensor) -> Tensor:
        """(n,) long cell index of commands (clamped to the grid)."""
        i = ((vx.double() - self.vx_edges[0]) / self.res_vx).floor().long().clamp_(0, self.n_vx - 1)
        j = ((wz.double() - self.wz_edges[0]) / self.res_wz).floor().long().clamp_(0, self.n_wz - 1)
        return i * self.n_wz + j

    def in_cells(self, cell_idx: Tensor, u: Tensor) -> Tensor:
        """(n, 3) float32 commands [v_x, v_y, ω_z] from uniforms ``u`` (n, 3) in [0, 1): uniform
        inside each given cell, v_y uniform in vy_range (float32 is the env's precision; 2^-24 of
        a cell is far below any tolerance)."""
        cmd = torch.addcmul(self._offset_lo, u, self._offset_span)
        centre = self._centres32[cell_idx]
        cmd[:, 0] += centre[:, 0]
        cmd[:, 2] += centre[:, 1]
        return cmd

    def __repr__(self) -> str:
        s = self.spec
        return (
            f"CommandGrid({self.n_vx}×{self.n_wz} cells of {self.res_vx:g}×{self.res_wz:g}, "
            f"v_x {list(s.vx_limits)}, ω_z {list(s.wz_limits)}, {int(self.initial_active.sum())} initially active)"
        )
