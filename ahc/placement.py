"""Where and as what this process trains: its device, rank, number of ranks, seed and envs.

:class:`Placement` is computed once (:meth:`Placement.of`, after :func:`ahc.launch.init`) and
passed down. The rules it applies live here, each once: the device ``device=auto`` means
(:func:`resolve_device`), every random stream's seed (:func:`stream_seed`, :func:`rank_seed`),
and the split of ``env.num_envs`` over the ranks (:func:`envs_per_rank`).

Imported without torch (the config validators use it); torch is imported where a device is made.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from ahc import distributed
from ahc.errors import ConfigError

if TYPE_CHECKING:
    import torch
    from omegaconf import DictConfig

# Random streams of ranks > 0: far from the curricula's streams 0 and 1 (ahc.curriculum.factory),
# and mixed with the seed, so seed=1 rank 0 and seed=0 rank 1 do not collide.
RANK_STREAM_BASE = 1000


def stream_seed(seed: int, stream: int) -> int:
    """A 63-bit seed for one random stream of the run (NumPy's SeedSequence mixing)."""
    import numpy as np

    hi, lo = np.random.SeedSequence([int(seed), int(stream)]).generate_state(2)
    return int((int(hi) << 32 | int(lo)) >> 1)


def rank_seed(seed: int, rank: int) -> int:
    """The seed of rank ``rank``'s random streams: ``seed`` itself on rank 0 (a one-process run
    is unchanged)."""
    if rank == 0:
        return int(seed)
    return stream_seed(int(seed), RANK_STREAM_BASE + int(rank))


def envs_per_rank(num_envs: int, world: int) -> int:
    """Each rank's share of the global ``env.num_envs``; ConfigError if the ranks do not divide it."""
    if world > 1 and num_envs % world:
        raise ConfigError(
            f"env.num_envs={num_envs}: not divisible by the {world} ranks "
            "(env.num_envs is the total over all ranks; each trains num_envs / ranks envs)"
        )
    return num_envs // world


def resolve_device(
    device: str | torch.device | None = None, sim: DictConfig | None = None, *, local_rank: int | None = None
) -> torch.device:
    """The torch device of a run's tensors.

    ``device`` ``auto`` (or None): cuda when CUDA is present, else cpu; given the ``sim`` config,
    cuda only where the simulator runs there (sim=warp: sim=mujoco steps on the CPU, so its envs
    stay there). Anything else as torch reads it. ``local_rank``: a data-parallel rank's bare
    ``cuda`` is its own GPU. With sim=warp the device must be ``sim.device`` (:func:`warp_device`).
    """
    import torch

    warp = sim is not None and sim.name == "warp"
    if device is None or str(device) == "auto":
        dev = torch.device("cuda" if torch.cuda.is_available() and (sim is None or warp) else "cpu")
    else:
        dev = torch.device(device)
    if local_rank is not None and dev.type == "cuda" and dev.index is None:
        dev = torch.device("cuda", local_rank)
    return warp_device(str(sim.device), dev) if warp and sim is not None else dev


def warp_device(sim_device: str, device: torch.device | str) -> torch.device:
    """The torch device of MuJoCo Warp's envs: ``device``, which must be the Warp device
    ``sim_device`` (arrays are shared, not copied), with a bare cuda's index filled in."""
    import torch

    dev = torch.device(device)
    want = torch.device(str(sim_device))
    if want.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(
            f"sim.device={sim_device}: CUDA is not available (sim=mujoco simulates on the CPU; sim.device=cpu "
            "runs MuJoCo Warp there, slowly)"
        )
    if dev.type == "cuda" and dev.index is None:
        dev = torch.device("cuda", torch.cuda.current_device())
    if want.type == "cuda" and want.index is None:
        want = torch.device("cuda", dev.index if dev.type == "cuda" else torch.cuda.current_device())
    if dev != want:
        raise ConfigError(
            f"sim.device={sim_device} but the envs live on {device}: MuJoCo Warp shares its arrays with "
            "torch without copies, so set device= and sim.device= to the same device"
        )
    return dev


@dataclasses.dataclass(frozen=True)
class Placement:
    """This process's part of a run: computed once, passed to what it builds.

    ``seed`` is this rank's (:func:`rank_seed`), ``num_envs`` its share of ``env.num_envs``.
    """

    device: torch.device
    seed: int
    num_envs: int
    rank: int = 0
    world: int = 1

    @classmethod
    def of(cls, cfg: DictConfig) -> Placement:
        """The placement of this process in a run of ``cfg``: the process group's rank and size
        (rank 0 of 1 outside one)."""
        rank, world = distributed.rank(), distributed.world_size()
        return cls(
            device=resolve_device(
                cfg.device, cfg.sim, local_rank=distributed.local_rank() if world > 1 else None
            ),
            seed=rank_seed(int(cfg.seed), rank),
            num_envs=envs_per_rank(int(cfg.env.num_envs), world),
            rank=rank,
            world=world,
        )

    @property
    def main(self) -> bool:
        """Rank 0: the one that writes the run folder."""
        return self.rank == 0

    def stream_seed(self, stream: int) -> int:
        """The seed of this rank's random stream ``stream``."""
        return stream_seed(self.seed, stream)

    def reseeded(self, seed: int) -> Placement:
        """The same placement with this rank's seed derived from ``seed`` instead."""
        return dataclasses.replace(self, seed=rank_seed(seed, self.rank))
