"""The Walk-These-Ways gait clock for a trot (Margolis & Agrawal 2023, the paper's ref [32]).

Each foot has a phase in [0, 1); a foot is in stance for the first ``duration`` of its cycle.
The trot offsets the diagonal pairs by half a cycle: FL and RR together, FR and RL together.
"""

from __future__ import annotations

import torch


class GaitClock:
    """Per-env gait phase advanced at the commanded step frequency."""

    def __init__(
        self,
        num_envs: int,
        device: torch.device,
        *,
        dt: float,
        trot_offset: float,
        duration: float,
        kappa: float,
    ):
        self.dt, self.duration, self.kappa = dt, duration, kappa
        # Foot order FL, FR, RL, RR: FL/RR lead by the trot offset (WTW's `phases`).
        self.offsets = torch.tensor([trot_offset, 0.0, 0.0, trot_offset], device=device)
        self.phase = torch.zeros(num_envs, device=device)

    def advance(self, frequency: torch.Tensor) -> None:
        torch.remainder(self.phase + self.dt * frequency, 1.0, out=self.phase)

    def reset(self, mask: torch.Tensor) -> None:
        self.phase.masked_fill_(mask, 0.0)

    @property
    def foot_phase(self) -> torch.Tensor:
        """(N, 4) phase of each foot in [0, 1)."""
        return torch.remainder(self.phase[:, None] + self.offsets, 1.0)

    def clock(self) -> torch.Tensor:
        """(N, 4) clock inputs sin(2π φ_foot) fed to the policy."""
        return torch.sin(2.0 * torch.pi * self.foot_phase)

    def desired_contact(self) -> torch.Tensor:
        """(N, 4) smoothed desired stance indicator in [0, 1] (WTW's von Mises-like CDF smoothing).

        The phase is remapped so that stance fills [0, 0.5) and swing [0.5, 1) whatever the
        duration, then the stance window is smoothed with a normal CDF of width κ.
        """
        phi = self.foot_phase
        d = self.duration
        remapped = torch.where(phi < d, phi * (0.5 / d), 0.5 + (phi - d) * (0.5 / (1.0 - d)))
        cdf = lambda x: torch.special.ndtr(x / self.kappa)  # noqa: E731
        return cdf(remapped) * (1 - cdf(remapped - 0.5)) + cdf(remapped - 1) * (1 - cdf(remapped - 1.5))
