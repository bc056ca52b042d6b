"""AHC's Elo-based velocity curriculum (paper §III-A, Eqs 2–9): a functional core independent of
the grid (:func:`elo_update`, :func:`pfsp_probabilities`) and :class:`EloCurriculum` on the
active cells. The readings the paper leaves open, and why ratings drift: docs/design.md §3."""

from __future__ import annotations

import math

import torch
from torch import Tensor

from ahc.curriculum.base import VelocityCurriculum
from ahc.curriculum.command_grid import CommandGrid
from ahc.curriculum.options import NEW_TASK_RATINGS, PARTICIPANTS, POLICY_SCORES

# The Elo logistic base and scale (the expectation 1 / (1 + 10^(ΔR/400))): part of Eqs 5 and 7.
_ELO_SCALE = 400.0
_LN10_OVER_SCALE = math.log(10.0) / _ELO_SCALE
# |x| beyond which log(1 + e^-|x|) < 2e-22, far below float64 resolution of any log-weight we
# compare: clamping there keeps exp() out of subnormal numbers, which are ~100× slower on CPU.
_LOG1P_EXP_CUTOFF = 50.0


def expected_score(r_i: Tensor, r_j: Tensor) -> Tensor:
    """1 / (1 + 10^((R_j − R_i)/400)): the expected score of i against j (Eqs 5, 7)."""
    return torch.sigmoid((r_i - r_j) * _LN10_OVER_SCALE)


def smoothed_win_rate(wins: Tensor, games: Tensor, delta: float) -> Tensor:
    """Eq 2: s_i = (m_i + δ) / (n_i + 2δ), float64."""
    return (wins.double() + delta) / (games.double() + 2.0 * delta)


def actual_scores(s: Tensor, participants: Tensor, *, tau: float, policy_score: str) -> Tensor:
    """Eqs 3–4: (N+1,) softmax scores S of the tasks (then the policy) from win rates s (N,).

    q_i = 1 − s_i; q_p = mean over participants of s_i (``"mean_win"``) or of q_i (``"paper"``).
    Non-participants score 0 and do not enter the softmax.
    """
    if policy_score not in POLICY_SCORES:
        raise ValueError(f"policy_score={policy_score!r}: must be one of {', '.join(POLICY_SCORES)}")
    m = participants.double()
    q_task = 1.0 - s
    basis = s if policy_score == "mean_win" else q_task
    q_policy = (basis * m).sum() / m.sum().clamp(min=1.0)
    q = torch.cat([q_task, q_policy[None]])
    players = torch.cat([participants.bool(), participants.new_ones(1, dtype=torch.bool)])
    return torch.softmax(torch.where(players, q / tau, torch.full_like(q, -math.inf)), dim=0)


def expected_scores(ratings: Tensor, players: Tensor) -> Tensor:
    """Eq 5: E_i = Σ_{j≠i} 1/(1 + 10^((R_j − R_i)/400)) / ((N+1)N/2) over the (N+1,) ``players``.

    One float64 matrix-vector product: Σ_{j≠i} = Σ_j m_j σ(R_i − R_j) − σ(0) (for a player i).
    The logits are clamped at ±50 (σ(−50) ≈ 2e-22, below float64 resolution next to 1): this
    keeps exp() out of subnormal numbers for runaway ratings and keeps σ(x) + σ(−x) = 1, so
    Σ E = 1 (zero-sum) still holds.
    """
    x = ratings.double() * _LN10_OVER_SCALE
    m = players.double()
    n_players = m.sum()
    logits = (x[:, None] - x[None, :]).clamp_(-_LOG1P_EXP_CUTOFF, _LOG1P_EXP_CUTOFF)
    won = torch.sigmoid_(logits) @ m - 0.5
    return torch.where(players, won, 0.0) / (n_players * (n_players - 1.0) / 2.0).clamp(min=1.0)


def _elo_step(
    ratings: Tensor,
    wins: Tensor,
    games: Tensor,
    participants: Tensor,
    *,
    k: float,
    tau: float,
    delta: float,
    policy_score: str,
) -> Tensor:
    """Eqs 2–6 over the tasks where ``participants`` is true (the rest keep their ratings).

    Masked rather than gathered so that the number of players never has to reach the host.
    """
    n = participants.double().sum()
    score = actual_scores(
        smoothed_win_rate(wins, games, delta), participants, tau=tau, policy_score=policy_score
    )
    players = torch.cat([participants.bool(), participants.new_ones(1, dtype=torch.bool)])
    expected = expected_scores(ratings, players)
    # Eq 6. The factor N also makes a batch with no participant a no-op.
    delta_r = torch.where(players, k * n * (score - expected), torch.zeros_like(score))
    return (ratings.double() + delta_r).to(ratings.dtype)


def elo_update(
    ratings: Tensor,
    wins: Tensor,
    games: Tensor,
    *,
    k: float,
    tau: float,
    delta: float,
    policy_score: str = "mean_win",
) -> Tensor:
    """One batch Elo update of N tasks and the policy (Eqs 2–6); returns the new ratings.

    ``ratings`` (N+1,): the N tasks first, the policy last. ``wins``, ``games`` (N,): the
    policy's wins against each task and the matchups played on it in this batch. Eq 2
    s_i = (m_i + δ)/(n_i + 2δ); Eq 3 q_i = 1 − s_i, q_p = mean(s_i) (``"mean_win"``) or
    mean(q_i) (``"paper"``, Eq 3 as printed); Eq 4 S = softmax(q/τ) over the N + 1 players;
    Eq 5 E_i = Σ_{j≠i} 1/(1 + 10^((R_j − R_i)/400)) / ((N+1)N/2); Eq 6 ΔR_i = K·N·(S_i − E_i).
    Σ S = Σ E = 1, so the update is zero-sum. Computed in float64, returned in ``ratings.dtype``.
    """
    if ratings.shape[0] != wins.shape[0] + 1 or wins.shape != games.shape:
        raise ValueError(f"ratings {tuple(ratings.shape)} must be (N+1,) for wins/games {tuple(wins.shape)}")
    everyone = torch.ones(wins.shape[0], dtype=torch.bool, device=wins.device)
    return _elo_step(ratings, wins, games, everyone, k=k, tau=tau, delta=delta, policy_score=policy_score)


def log_sigmoid(x: Tensor) -> Tensor:
    """log σ(x) = min(x, 0) − log(1 + e^−|x|), without subnormal intermediates."""
    return torch.clamp(x, max=0.0) - torch.log1p(torch.exp(-x.abs().clamp(max=_LOG1P_EXP_CUTOFF)))


def _pfsp_log_weights(task_ratings: Tensor, policy_rating: Tensor, alpha: float, beta: float) -> Tensor:
    # log f(e; α, β) up to log B(α, β), with log e and log(1 − e) as log-sigmoids of the rating
    # gap: exact where e itself would round to 0 or 1 (gaps beyond ~±6000 points in float64).
    x = (task_ratings.double() - policy_rating.double()) * _LN10_OVER_SCALE
    return (alpha - 1.0) * log_sigmoid(x) + (beta - 1.0) * log_sigmoid(-x)


def _normalise_log(logw: Tensor, mask: Tensor) -> Tensor:
    """Softmax of log-weights over ``mask``; uniform over ``mask`` if none is finite."""
    ok = mask & torch.isfinite(logw)
    probs = torch.nan_to_num(torch.softmax(torch.where(ok, logw, -math.inf), dim=0), nan=0.0)
    uniform = mask.double() / mask.sum().clamp(min=1)
    return torch.where(ok.any(), probs, uniform)


def pfsp_probabilities(
    task_ratings: Tensor, policy_rating: Tensor | float, *, alpha: float, beta: float
) -> Tensor:
    """PFSP sampling probabilities of N tasks (Eqs 7–9), (N,) float64 summing to 1.

    Eq 7 e_i = 1/(1 + 10^((R_p − R_i)/400)), the task's expected score against the policy;
    Eqs 8–9 P(i) ∝ Beta pdf f(e_i; α, β). Computed in log space in float64 (log-sigmoid of the
    rating gap, then a softmax), so the pdf never underflows and B(α, β) cancels. Degenerate
    inputs: gaps so large that e_i rounds to 0 or 1 still get their (log) density rather than
    0 or inf, so all-underflow cannot happen for finite ratings; tasks with non-finite ratings
    get probability 0, and if no task has a finite weight the distribution is uniform.
    """
    policy_rating = torch.as_tensor(policy_rating, dtype=torch.float64, device=task_ratings.device)
    logw = _pfsp_log_weights(task_ratings, policy_rating, alpha, beta)
    mask = torch.ones_like(logw, dtype=torch.bool)
    return _normalise_log(logw, mask)


class EloCurriculum(VelocityCurriculum):
    """AHC velocity curriculum: Elo-rated cells (Eqs 2–6), PFSP sampling (Eqs 7–9).

    Active tasks grow by the grid curriculum's rule: a success on an active cell activates its
    8 neighbours. Per :meth:`update`: the Elo update of this batch's participants, then the
    expansion, new tasks entering at ``new_task_rating`` (``parent``: the mean post-update
    rating of the cells whose success activated it; ``policy``; ``initial``).
    """

    name = "elo"

    def __init__(
        self,
        grid: CommandGrid,
        *,
        k: float,
        tau: float,
        delta: float,
        alpha: float,
        beta: float,
        initial_rating: float,
        new_task_rating: str,
        policy_score: str,
        participants: str,
        seed: int,
        device: torch.device | str,
        update_every: int = 1,
    ):
        super().__init__(grid, seed=seed, device=device)
        if int(update_every) < 1:
            raise ValueError(f"update_every={update_every!r}: must be an integer >= 1")
        for key, value, choices in (
            ("new_task_rating", new_task_rating, NEW_TASK_RATINGS),
            ("policy_score", policy_score, POLICY_SCORES),
            ("participants", participants, PARTICIPANTS),
        ):
            if value not in choices:
                raise ValueError(f"{key}={value!r}: must be one of {', '.join(choices)}")
        self.k, self.tau, self.delta = float(k), float(tau), float(delta)
        self.alpha, self.beta = float(alpha), float(beta)
        self.initial_rating = float(initial_rating)
        self.new_task_rating = new_task_rating
        self.policy_score = policy_score
        self.participants = participants
        self.update_every = int(update_every)
        # Tasks first, the policy last, as in elo_update.
        self.ratings = self._persist(
            "ratings",
            torch.full((grid.n_cells + 1,), self.initial_rating, dtype=torch.float64, device=self.device),
            fingerprint=True,
        )
        # The matchups since the last rating update (the same on every rank: filled from the
        # reduced batch). Checkpoints from before windowed updates lack them: empty windows.
        zeros = lambda: torch.zeros(grid.n_cells, dtype=torch.float64, device=self.device)  # noqa: E731
        self._window_wins = self._persist("window_wins", zeros(), fingerprint=True, optional=True)
        self._window_games = self._persist("window_games", zeros(), fingerprint=True, optional=True)

    @property
    def policy_rating(self) -> Tensor:
        return self.ratings[-1].clone()

    @property
    def task_ratings(self) -> Tensor:
        return self.ratings[:-1]

    def _probabilities(self) -> Tensor:
        logw = _pfsp_log_weights(self.task_ratings, self.ratings[-1], self.alpha, self.beta)
        return _normalise_log(logw, self.active)

    def _apply_batch(self, wins: Tensor, games: Tensor) -> dict[str, Tensor]:
        before = self.ratings[-1].clone()
        self._window_wins += wins
        self._window_games += games
        # Ratings move once per `update_every` iterations, on all of the window's matchups;
        # expansion (below) follows every iteration's wins.
        if (self.iteration + 1) % self.update_every == 0:
            w, g = self._window_wins, self._window_games
            players = self.active & (g > 0) if self.participants == "played" else self.active.clone()
            new_ratings = _elo_step(
                self.ratings, w, g, players, k=self.k, tau=self.tau, delta=self.delta,
                policy_score=self.policy_score,
            )  # fmt: skip
            self.ratings.copy_(new_ratings)
            w.zero_()
            g.zero_()
        else:
            players = torch.zeros_like(self.active)
        seeds = self.active & (wins > 0)
        grown = self.grid.expand(seeds)
        new = grown & ~self.active
        if self.new_task_rating == "parent":
            grid = self.grid
            parent_of = (seeds[:, None] & grid.block_mask).reshape(-1).double()
            r_sum = torch.zeros(grid.n_cells, dtype=torch.float64, device=self.device)
            r_sum.index_add_(
                0,
                grid.block.reshape(-1),
                parent_of * self.task_ratings.repeat_interleave(grid.block.shape[1]),
            )
            count = torch.zeros_like(r_sum).index_add_(0, grid.block.reshape(-1), parent_of)
            fresh = r_sum / count.clamp(min=1.0)
        elif self.new_task_rating == "policy":
            fresh = self.ratings[-1].expand(self.grid.n_cells)
        else:
            fresh = torch.full_like(self.task_ratings, self.initial_rating)
        self.ratings[:-1] = torch.where(new, fresh, self.task_ratings)
        self.active |= grown
        return {
            "participants": players.sum(),
            "new_tasks": new.sum(),
            "policy_rating_change": self.ratings[-1] - before,
        }

    def summary(self) -> dict[str, Tensor]:
        out = super().summary()
        a = self.active
        out["mean_task_rating"] = torch.where(a, self.task_ratings, 0.0).sum() / a.sum().clamp(min=1)
        return out

    def _snapshot_extra(self) -> dict[str, Tensor]:
        expected = torch.where(self.active, expected_score(self.task_ratings, self.ratings[-1]), math.nan)
        return {
            "ratings": torch.where(self.active, self.task_ratings, math.nan),
            "task_expected_score": expected,
        }
