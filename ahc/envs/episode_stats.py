"""The task's per-env episode sums and the per-iteration totals the trainer logs."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict

from ahc import distributed
from ahc.inplace import load_tree


class EpisodeStats:
    """Per-env running sums and the per-iteration totals the trainer logs (one host sync).

    ``terms`` are the reward function's weighted terms: each one's sum over an episode is logged
    per finished episode (``rew_<term>``, as legged_gym and rsl_rl log ``Episode/rew_<term>``).
    Like every task buffer, the sums are persistent tensors updated in place, so the step that
    feeds them stays capturable in a CUDA graph.
    """

    KEYS = ("episodes", "falls", "blowups", "return", "length", "terms")
    # Logged whether or not their scale is zero (metrics.csv has always had these columns).
    ALWAYS = ("tracking_lin_vel", "tracking_ang_vel")

    def __init__(self, n: int, device: torch.device, terms: Sequence[str] = ALWAYS):
        z = lambda: torch.zeros(n, device=device)  # noqa: E731
        self.term_names = tuple(terms)
        # Per-env running sums, zeroed when an env's episode starts.
        self.sums = TensorDict(
            ret=z(),
            energy=z(),
            distance=z(),
            time=z(),
            mass_time=z(),
            term_sums=torch.zeros(n, len(self.term_names), device=device),
            batch_size=[n],
        )
        self.totals = {k: torch.zeros((), device=device) for k in self.KEYS}
        self.totals["terms"] = torch.zeros(len(self.term_names), device=device)
        self.step_sums = {k: torch.zeros((), device=device) for k in ("power", "vx_err", "wz_err", "steps")}
        # All of them under their checkpoint keys (the same tensors), for save and load.
        self._persistent = TensorDict({**self.sums, "totals": self.totals, "step_sums": self.step_sums})

    def state_dict(self) -> dict:
        return {**self._persistent.clone().to_dict(), "term_names": list(self.term_names)}

    def load_state_dict(self, state: dict) -> None:
        if list(state.get("term_names", self.term_names)) != list(self.term_names):
            raise ValueError(
                f"task state sums reward terms {state.get('term_names')}, this task {list(self.term_names)}"
            )
        # Checkpoints from before the per-term sums lack them: those start at 0.
        load_tree(self._persistent, state, "task state", partial=True, prefix="stats.")

    def reset(self, mask: torch.Tensor) -> None:
        self.sums.masked_fill_(mask, 0.0)

    def add(self, reward, terms, s, cmd, power, total_mass, dt, blown=None) -> None:
        sums = self.sums
        sums["ret"].add_(reward)
        if self.term_names:
            step = torch.stack(
                [terms[k] if k in terms else torch.zeros_like(reward) for k in self.term_names], 1
            )
            if blown is not None:  # as the reward: a blown-up step counts nothing
                step = step.masked_fill(blown[:, None], 0.0)
            sums["term_sums"].add_(step)
        # Eq 14 accumulators: energy ∫P dt, distance travelled, mass·time for the mean weight.
        sums["energy"].add_(power * dt)
        sums["distance"].add_(torch.linalg.vector_norm(s["lin_vel"][:, :2], dim=1) * dt)
        sums["time"].add_(dt)
        sums["mass_time"].add_(total_mass * dt)
        self.step_sums["power"] += power.sum()
        self.step_sums["vx_err"] += (cmd[:, 0] - s["lin_vel"][:, 0]).abs().sum()
        self.step_sums["wz_err"] += (cmd[:, 2] - s["ang_vel"][:, 2]).abs().sum()
        self.step_sums["steps"] += power.numel()

    def finish(self, done, fell, blown, episode_step) -> None:
        d = done.float()
        t = self.totals
        t["episodes"] += d.sum()
        t["falls"] += fell.float().sum()
        t["blowups"] += blown.float().sum()
        t["return"] += (self.sums["ret"] * d).sum()
        t["length"] += (episode_step.float() * d).sum()
        t["terms"] += (self.sums["term_sums"] * d[:, None]).sum(0)

    def reduce_(self) -> None:
        """Data-parallel training, before :meth:`pop`: the iteration's totals summed over ranks in
        place, so that the logged means are over every rank's episodes (a no-op in one process)."""
        distributed.sum_in_place_([*self.totals.values(), *self.step_sums.values()])

    def pop(self) -> dict[str, float]:
        """Means over the episodes that ended since the last pop (NaN when none did)."""
        parts = {**self.totals, **self.step_sums}
        vals = torch.cat([v.reshape(-1) for v in parts.values()]).tolist()
        for v in parts.values():
            v.zero_()
        names = [n for k in parts for n in ([f"term.{t}" for t in self.term_names] if k == "terms" else [k])]
        flat = dict(zip(names, vals, strict=True))
        eps = flat["episodes"]
        per_ep = (lambda x: x / eps) if eps > 0 else (lambda x: float("nan"))
        steps = max(flat["steps"], 1.0)
        out = {
            "episodes": eps,
            "falls": flat["falls"],
            "blowups": flat["blowups"],
            "fall_rate": per_ep(flat["falls"]),
            "episode_return": per_ep(flat["return"]),
            "episode_length": per_ep(flat["length"]),
        }
        for name in dict.fromkeys([*self.ALWAYS, *self.term_names]):
            out[f"rew_{name}"] = per_ep(flat.get(f"term.{name}", 0.0))
        out.update(
            power=flat["power"] / steps,
            vx_abs_err=flat["vx_err"] / steps,
            wz_abs_err=flat["wz_err"] / steps,
        )
        return out
